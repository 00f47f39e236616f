// Resource limits of every job and every input file, in one place (issue 19).
// A request beyond a limit is refused before any work, with a message that
// names the flag or field, the value and the limit (README "Limits").
//
// The limits are far above anything the paper or krbms's own runs need (the
// paper: 20 trials, 3 held-out trials, 3 h at 1 s = 10 800 steps a charge;
// `krbms reproduce`: ~60 000 charges) and low enough that a run at a limit
// still fits in memory (issue 25 item 7): a charge of a grid holds its
// record and its task, ~420 bytes (kRunBytesPerCharge), so the largest grid
// needs ~1 GB; its requests are made when they run and its files (runs.csv,
// runs.mat, grid.json) are written a run at a time; a trace (--trace)
// streams to disk as the charge runs, a few MB whatever its length.
#pragma once
#include <cstdint>
#include <string>

namespace krbms::limits {

/// Trials per (cell, scenario, method): --trials, Python trials=.
inline constexpr std::uint64_t kMaxTrials = 10'000;
/// Held-out trials per cell for the MPC / EKF tuning: --heldout-trials.
inline constexpr std::uint64_t kMaxHeldoutTrials = 1'000;
/// Steps of one charge, ceil(horizon_s / dt_s): 30 days at 1 s is 2.6 M; a
/// step costs ~0.2-1 us, so the limit is at most ~10 s of one core a charge.
inline constexpr std::uint64_t kMaxStepsPerCharge = 10'000'000;
/// Worker threads of one job: --threads of every subcommand, Python threads=
/// (docs/safety.md has said 0-1024 since issue 19). More threads than charges
/// are never started; one the system refuses to start is done without.
inline constexpr std::uint64_t kMaxThreads = 1024;
/// Charges of one run (cells x scenarios x methods x trials, plus tuning).
inline constexpr std::uint64_t kMaxChargesPerRun = 2'000'000;
/// Memory a charge of a run holds until the run's files are written (its
/// record, task and dispatch): 420 bytes measured (peak heap of an 80 000
/// charge grid / 80 000, heaptrack), rounded up; 2 * 10^6 charges ~1 GB.
inline constexpr std::uint64_t kRunBytesPerCharge = 512;

/// A drive-cycle CSV ("Run d.csv"): a 1 Hz cycle of 30 days is ~60 MB.
inline constexpr std::uint64_t kMaxDriveCycleBytes = 256ull << 20;
/// Rows of the drive cycles of one protocol, each file counted once (a file
/// named by many steps is held once): 10^7 rows (115 days at 1 Hz) are 160 MB
/// of memory, 16 bytes a row; the file is read in 64 KiB pieces, never whole.
inline constexpr std::uint64_t kMaxDriveCycleRows = 10'000'000;

/// Open-loop fuzz sequences of `krbms faults` per (method, scalar, mode):
/// --fuzz-sequences. The full campaign runs 10^5 (about a minute on two
/// cores); 10^7 is a hundred times that. Memory does not grow with it.
inline constexpr std::uint64_t kMaxFuzzSequences = 10'000'000;
/// Their steps per group, --fuzz-sequences x --fuzz-steps (10^5 x 64 =
/// 6.4 * 10^6 by default): 10^9 steps of 44 groups are ~10 h of one core.
/// Steps of one fuzz sequence (krbms faults --fuzz-steps).
inline constexpr int kMaxFuzzSteps = 100'000;
inline constexpr std::uint64_t kMaxFuzzStepsPerGroup = 1'000'000'000;

/// TOML input files (cells, scenarios, supervisors, fault plans, methods):
/// a krbms TOML file is a few KB; 4 MiB leaves room for comments.
inline constexpr std::uint64_t kMaxTomlBytes = 4ull << 20;
/// The shape of a TOML file, checked by a pre-scan before toml++ parses it
/// (issue 25): toml++ 3.3 builds the tree and then walks it (source regions,
/// destruction) recursively, one stack frame per level, and a key of n
/// dotted parts or a [table] header of n parts is n nested tables. 50 000
/// parts (a 100 KB file) overflowed the 8 MB main stack (SIGSEGV, and the
/// Python interpreter with it); its own limit, 256 nested values
/// (TOML_MAX_NESTED_VALUES), covers arrays and inline tables only. A krbms
/// file uses at most 2 dotted parts ("ocv.soc"), nests arrays at most 1
/// deep and its tree at most 4 deep (root > [[fault]] > table > value); the
/// bounds below are 16-32 times that, and a file at all three bounds needs
/// ~20 KB of stack (measured: ~100-160 bytes a level at -O2).
/// Parts of one dotted key, of a key = value line or a [table] header.
inline constexpr int kMaxTomlKeyParts = 64;
/// Arrays and inline tables open at once inside one value: [[[...]]], {a={a=...}}.
inline constexpr int kMaxTomlValueNesting = 32;
/// Depth of the parsed tree, the root table counted as 1: a [table] header's
/// parts, plus each key's parts, plus each array or inline table around it.
inline constexpr int kMaxTomlTreeDepth = 128;
/// JSON files krbms reads back (grid.json of a shard for `merge`): a grid at
/// kMaxChargesPerRun writes ~600 MB; refused above 1 GiB.
inline constexpr std::uint64_t kMaxJsonBytes = 1ull << 30;
/// Samples of one data.step element of a NASA .mat file: a real RW step
/// holds at most a few 10^4 samples (docs/nasa.md). 2 M samples x 5
/// channels x 8 bytes = 80 MB, the largest buffer the reader allocates.
inline constexpr std::uint64_t kMaxMatSamplesPerStep = 2'000'000;
/// A compressed .mat variable may not inflate to more than this multiple of
/// the whole file's size (plus kMatInflateSlackBytes): real RW files compress
/// doubles ~2-4:1; deflate's own bound is 1032:1 (zlib FAQ).
inline constexpr std::uint64_t kMaxMatInflateRatio = 16;
inline constexpr std::uint64_t kMatInflateSlackBytes = 16ull << 20;

// ---- The physical range of the plant and of the currents it is driven with (issue 25)
//
// The twin (sim/plant.hpp) is a 2-RC circuit with a lumped thermal mass and
// an OCV table over SOC 0..1; nothing in it stops a current, so before
// issue 25 an impossible drive gave impossible states with exit 0 (SOC 134
// and 8e7 degC at 1e6 A, SOC 2.97 for a controller believing the OCV 0.5 V
// low, 526 000 degC for ea_j_per_mol = 200000 at -40 degC). A run whose
// plant leaves the range below stops with an InputError naming the state,
// the time and the charge; no state is clamped.

/// Largest current magnitude a protocol step, a drive cycle, a power step
/// (P / V) or a measured current (`krbms validate`) may ask of a cell, in C
/// (of one_c_a(cell, scenario), or of q_fresh_ah for measured data). Above
/// the pulse rating of the most powerful cylindrical Li-ion cells (A123
/// ANR26650M1-B datasheet: 2.5 Ah, 120 A for 10 s = 48 C) and 5 times the
/// schema's 10 C ceiling of a controller's current (c_rate, i_max_c_rate).
/// With dt_s <= 60 s one interval moves the SOC by at most 50/60 = 0.83.
inline constexpr double kMaxCurrentCRate = 50.0;
/// The plant's SOC stays within [kMinPlantSoc, kMaxPlantSoc]. The OCV table
/// ends at SOC 0 and 1 and its end segments are extrapolated beyond
/// (docs/assumptions.md A4), and a cell is charged past full in the fault
/// campaign's unsupervised runs
/// (a stuck or biased sensor: up to SOC 1.29 over the 37 440 charges of
/// `krbms faults`, measured 2026-12, docs/safety.md section 3) and
/// past empty by a protocol step that ends one interval after crossing 0 or 1
/// ("soc limit", docs/protocols.md), so the bounds are where a cell's abuse
/// tests end rather than 0 and 1: an overcharge test ends at 250 % SOC
/// (Sandia's recommended practices for abuse testing, SAND2017-6925), a
/// forced discharge drives a fully discharged cell by one rated capacity
/// (UN Manual of Tests and Criteria, 38.3.4.8 test T.8), i.e. to -100 %.
inline constexpr double kMinPlantSoc = -1.0;
inline constexpr double kMaxPlantSoc = 2.5;
/// The plant's temperature stays within [kMinPlantTempC, kMaxPlantTempC].
/// Above: a Li-ion cell's SEI decomposes from ~90-120 degC and its separator
/// melts at ~130-165 degC, the start of thermal runaway (Wang et al., J.
/// Power Sources 208 (2012) 210-224; Feng et al., Energy Storage Materials 10
/// (2018) 246-267), which the lumped thermal model does not have: a model
/// temperature above 150 degC describes no real cell. Below: 20 K under the
/// coldest ambient the schema accepts (-40 degC); the plant falls below its
/// ambient only by the reversible heat I (V1 + V2) after a current reversal.
inline constexpr double kMinPlantTempC = -60.0;
inline constexpr double kMaxPlantTempC = 150.0;
/// The Arrhenius factor exp(Ea/R (1/T_amb - 1/T_ref)) of every resistance at
/// a scenario's ambient stays within [1/kMaxArrheniusFactor, kMaxArrheniusFactor]:
/// the schema takes ea_j_per_mol (0-200 kJ/mol) and t_amb_c (-40..80 degC)
/// one at a time, and 200 kJ/mol at -40 degC multiplies R0 by 6e9. A real
/// 18650 cell at -40 degC delivers 1.25 % of its 20 degC power density, a
/// resistance about 80 times higher (Nagasubramanian, J. Appl. Electrochem.
/// 31 (2001) 99-104); the paper's 25 kJ/mol gives 16.6 there. The bound is
/// three orders of magnitude, as the schema's sizes are.
inline constexpr double kMaxArrheniusFactor = 1000.0;
/// Largest measured voltage magnitude `krbms validate` compares with the
/// twin: twice the highest OCV a cell may have (5 V, validate(CellParams)).
inline constexpr double kMaxMeasuredVolt = 10.0;
/// "about 1.2 GB of memory" for a count of bytes (MB below 1 GB).
std::string memory_text(double bytes);
/// The why of a charge-limit message: the flag and the memory it would take,
/// e.g. "--trials 10000; about 6.9 GB of memory at ~512 bytes a charge".
std::string charges_why(std::uint64_t trials, double charges);

/// "<what> = <value> is more than the limit of <limit> (<why>)": throws
/// UsageError when value > limit.
void check_limit(const std::string& what, std::uint64_t value, std::uint64_t limit, const std::string& why = "");
/// ceil(horizon_s / dt_s) as a count (saturating; NaN and <= 0 give the max).
std::uint64_t steps_of(double horizon_s, double dt_s);

}  // namespace krbms::limits
