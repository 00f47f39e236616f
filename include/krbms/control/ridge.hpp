// Closed-form ridge regression (spec §5.4): w = (Phi^T Phi + lambda I)^-1 Phi^T y.
//  - ridge_solve: on a fixed-size window, by Cholesky (Eigen LLT); the
//    reference solver (tests, offline fits). Rows beyond the filled part of
//    the window must be zero (they then add nothing to Phi^T Phi or Phi^T y).
//  - ridge_solve_packed: on the normal equations kept as packed statistics,
//    by a fixed-size LDL^T factorization (the controllers' refit).
#pragma once
#include <Eigen/Cholesky>
#include <Eigen/Core>
#include <cmath>
#include <limits>

namespace krbms {

template <class S, int kRows, int kCols>
using WindowMatrix = Eigen::Matrix<S, kRows, kCols, (kCols == 1 ? Eigen::ColMajor : Eigen::RowMajor)>;

/// Solves the ridge system; returns false and leaves `w` untouched when the
/// factorization fails or the solution is not finite.
template <class S, int kRows, int kCols>
bool ridge_solve(const WindowMatrix<S, kRows, kCols>& phi, const Eigen::Matrix<S, kRows, 1>& y, S lambda,
                 Eigen::Matrix<S, kCols, 1>& w) noexcept {
  Eigen::Matrix<S, kCols, kCols> gram;
  gram.noalias() = phi.transpose() * phi;
  gram.diagonal().array() += lambda;
  const Eigen::Matrix<S, kCols, 1> rhs = phi.transpose() * y;
  const Eigen::LLT<Eigen::Matrix<S, kCols, kCols>> llt(gram);
  if (llt.info() != Eigen::Success) return false;
  const Eigen::Matrix<S, kCols, 1> sol = llt.solve(rhs);
  if (!sol.allFinite()) return false;
  w = sol;
  return true;
}

/// Storage of a symmetric N x N matrix (N even) as its lower triangle packed
/// column by column, each column starting at an even row so that every column
/// begins on a 16-byte boundary and can be processed in aligned pairs: column
/// j holds rows start(j) = j rounded down to even .. N-1 (for odd j the first
/// entry is row j - 1, the symmetric partner G(j, j-1) of an upper entry).
/// N = 16: 144 entries instead of 136.
template <int N>
struct PairPacked {
  static_assert(N >= 2 && N % 2 == 0, "pairwise columns need an even size");
  static constexpr int start(int j) noexcept { return j & ~1; }
  /// First stored entry of column j: columns 2m and 2m+1 both hold N - 2m entries.
  static constexpr int offset(int j) noexcept {
    const int pairs = j / 2;
    return 2 * pairs * N - 2 * pairs * (pairs - 1) + (j & 1) * (N - 2 * pairs);
  }
  static constexpr int kSize = offset(N);
  static_assert(kSize == offset(N - 1) + N - start(N - 1), "the columns tile the storage");
  /// Index of G(i, j) for start(j) <= i < N.
  static constexpr int index(int i, int j) noexcept { return offset(j) + i - start(j); }
};

/// Two lanes of S as one vector (GCC/Clang vector extension): one SIMD
/// register on x86-64 and NEON targets, plain scalar pairs elsewhere.
template <class S>
struct Lanes2;
template <>
struct Lanes2<double> {
  typedef double type __attribute__((vector_size(2 * sizeof(double))));
};
template <>
struct Lanes2<float> {
  typedef float type __attribute__((vector_size(2 * sizeof(float))));
};

/// Solves (G + lambda I) w = b, G symmetric positive semi-definite stored as
/// PairPacked<N>, by the square-root-free Cholesky factorization
/// G + lambda I = L D L^T without pivoting (Golub & Van Loan, "Matrix
/// Computations", 4th ed., §4.1-4.2: a symmetric positive definite matrix
/// needs no pivoting and the factorization is as stable as Cholesky's).
/// Returns false and leaves `w` untouched when a pivot is not positive and
/// finite (the matrix is not positive definite to working precision) or the
/// solution is not finite.
///
/// Why not Eigen's LLT here: for 16 x 16 Eigen's dynamic-size panel updates
/// and blocked triangular solves cost about twice this (krbms bench: refit),
/// and the refit is on the controller's step path. Here the columns are
/// updated in aligned pairs of rows (the compiler's SIMD), b is eliminated as
/// an extra column (the forward solve costs no latency), each pivot's
/// reciprocal is started as soon as its column is final, and no square root
/// or division sits in the back substitution. ridge_solve (Eigen LLT) stays
/// the reference the tests compare against.
template <class S, int N>
bool ridge_solve_packed(const S* g_packed, S lambda, const S* b, S* w) noexcept {
  using P = PairPacked<N>;
  alignas(16) S a[P::kSize];
  for (int k = 0; k < P::kSize; ++k) a[k] = g_packed[k];
  for (int j = 0; j < N; ++j) a[P::index(j, j)] += lambda;
  S* col[N];  // col[j][i] = entry (i, j), start(j) <= i < N
  for (int j = 0; j < N; ++j) col[j] = a + P::offset(j) - P::start(j);
  S z[N];
  for (int i = 0; i < N; ++i) z[i] = b[i];
  S rd[N];  // 1 / d_k
  const auto pivot_ok = [](S d) { return d > S(0) && d <= std::numeric_limits<S>::max(); };
  if (!pivot_ok(col[0][0])) return false;
  S r_next = S(1) / col[0][0];
  for (int k = 0; k < N; ++k) {
    const S r = r_next;
    rd[k] = r;
    const S* ck = col[k];
    for (int j = k + 1; j < N; ++j) {  // A(i, j) -= A(i, k) L(j, k), i >= j
      const S c = ck[j] * r;
      S* cj = col[j];
      for (int i = P::start(j); i < N; i += 2) {  // both loads before both stores: one SIMD pair
        const S a0 = cj[i] - ck[i] * c, a1 = cj[i + 1] - ck[i + 1] * c;
        cj[i] = a0;
        cj[i + 1] = a1;
      }
      if (j == k + 1) {  // column k+1 is final: start its pivot's division now
        if (!pivot_ok(cj[j])) return false;
        r_next = S(1) / cj[j];
      }
    }
    const S zk = z[k] * r;
    for (int i = k + 1; i < N; ++i) z[i] -= ck[i] * zk;  // z <- L^-1 b, as an extra column
  }
  // x = L^-T D^-1 z, L(i, j) = A(i, j) / d_j; the newest x_{j+1} enters last.
  for (int j = N - 1; j >= 0; --j) {
    const S* cj = col[j];
    S s = S(0);
    for (int i = N - 1; i > j; --i) s += cj[i] * z[i];
    z[j] = (z[j] - s) * rd[j];
  }
  for (int i = 0; i < N; ++i)
    if (!std::isfinite(static_cast<double>(z[i]))) return false;
  for (int i = 0; i < N; ++i) w[i] = z[i];
  return true;
}

}  // namespace krbms
