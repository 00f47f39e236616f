// Physical constants and the K-R paper's fixed values, each in one place with
// its source. Everything that is an *open* choice of the spec is marked OPEN
// and listed in docs/assumptions.md.
#pragma once

#include <limits>

namespace krbms {
/// "No value": a quiet NaN (an estimate not made, a statistic of no samples).
inline constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
/// "No bound": positive infinity.
inline constexpr double kInf = std::numeric_limits<double>::infinity();

namespace phys {
/// Molar gas constant [J/(mol K)] (CODATA 2018, exact).
inline constexpr double kGasConstant_j_per_mol_k = 8.314462618;
/// Offset between degrees Celsius and kelvin.
inline constexpr double kCelsiusToKelvin = 273.15;
/// Seconds per hour (Ah -> coulomb).
inline constexpr double kSecondsPerHour = 3600.0;
}  // namespace phys

namespace paper {
// Pasupuleti 2026 (doi 10.21203/rs.3.rs-9454069/v1), restated in
// ../shared/spec/kr-method.md; section numbers refer to that spec.
inline constexpr double kVTarget_v = 4.20;            ///< §1 target voltage
inline constexpr double kDt_s = 1.0;                  ///< §1 control period
inline constexpr double kEa_j_per_mol = 25000.0;      ///< §2 Arrhenius activation energy
inline constexpr double kTRef_k = 298.15;             ///< §2 Arrhenius reference
inline constexpr double kR0GrowthAtSoh80 = 0.80;      ///< §2 R0 +80 % at SOH 0.80
inline constexpr double kRrcGrowthAtSoh80 = 0.50;     ///< §2 R1, R2 +50 % at SOH 0.80
inline constexpr double kHa_w_per_k = 0.15;           ///< §2 18650, forced convection
inline constexpr double kSigmaV_v = 0.002;            ///< §3
inline constexpr double kSigmaI_a = 0.050;            ///< §3
inline constexpr double kSigmaT_c = 0.5;              ///< §3
inline constexpr double kSigmaSoc = 0.005;            ///< §3
inline constexpr int kReservoirUnits = 16;            ///< §5.4
inline constexpr int kFeatures = 8;                   ///< §5.4
inline constexpr int kWindow = 60;                    ///< §5.4 sliding window [samples]
inline constexpr int kRefitEvery = 10;                ///< §5.4 refit period [steps of 1 s]
inline constexpr double kRMax_a = 0.5;                ///< §5.4 clamp on R
}  // namespace paper
}  // namespace krbms
