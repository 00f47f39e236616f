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
#include <cstring>
#include <limits>

#include "krbms/base/simd.hpp"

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

/// kBytes bytes of S as one vector (GCC/Clang vector extension).
template <class S, int kBytes>
struct VecOf {
  typedef S type __attribute__((vector_size(kBytes)));
};

/// Two lanes of S as one vector: one SIMD register on x86-64 and NEON
/// targets, plain scalar pairs elsewhere.
template <class S>
struct Lanes2 {
  using type = typename VecOf<S, 2 * static_cast<int>(sizeof(S))>::type;
};

/// G += h h^T - o o^T on PairPacked<N> storage, entry by entry
/// G(i, j) = G(i, j) + (h_i h_j - o_i o_j): the plain loop, the reference
/// packed_rank2_update is tested against (and the scalar build's).
template <class S, int N>
inline void packed_rank2_update_reference(S* g, const S* h, const S* o) noexcept {
  using P = PairPacked<N>;
  S* col = g;
  for (int j = 0; j < N; col += N - P::start(j), ++j)
    for (int i = P::start(j); i < N; ++i) col[i - P::start(j)] += h[i] * h[j] - o[i] * o[j];
}

/// c[k] += h[k] hj - o[k] oj for the lanes of one vector (unaligned loads
/// and store): packed_rank2_update's step (hj, oj broadcast to every lane).
template <class Vec, class S>
__attribute__((always_inline)) inline void rank2_lanes(S* c, const S* h, const S* o, S hj, S oj) noexcept {
  Vec cv, hv, ov;
  std::memcpy(&cv, c, sizeof cv);
  std::memcpy(&hv, h, sizeof hv);
  std::memcpy(&ov, o, sizeof ov);
  cv = cv + (hv * hj - ov * oj);
  std::memcpy(c, &cv, sizeof cv);
}

/// p[k] = p[k] - a[k] s[k] for the lanes of one vector (unaligned load and
/// store): the elimination step of z <- L^-1 b in the LDL^T solves below.
template <class Vec, class S>
__attribute__((always_inline)) inline void sub_product_lanes(S* p, const Vec& a, const Vec& s) noexcept {
  Vec x;
  std::memcpy(&x, p, sizeof x);
  x = x - a * s;
  std::memcpy(p, &x, sizeof x);
}

/// The update column by column in vectors of kBytes from each column's first
/// stored row, then the rest: four floats when kBytes is 32, and a last
/// pair (column lengths are even). The same products and sums per entry as
/// the reference.
template <class S, int N, int kBytes>
__attribute__((always_inline)) inline void rank2_columns(S* g, const S* h, const S* o) noexcept {
  using P = PairPacked<N>;
  constexpr int kL = kBytes / static_cast<int>(sizeof(S));
#pragma GCC unroll 16
  for (int j = 0; j < N; ++j) {
    S* const cj = g + P::offset(j) - P::start(j);  // cj[i] = G(i, j)
    const S hj = h[j], oj = o[j];
    int i = P::start(j);
    if constexpr (kL == 4 && sizeof(S) == 8) {
      // Quads of doubles on the grid of ridge_solve_packed_avx (rows 4q..4q+3,
      // a leading pair before the first): the refit that follows loads each
      // quad and pair as it was stored here, so the loads are forwarded from
      // the stores instead of waiting for them to reach the cache.
      if (i % 4 == 2) {
        rank2_lanes<typename Lanes2<S>::type>(cj + i, h + i, o + i, hj, oj);
        i += 2;
      }
    }
#pragma GCC unroll 8
    for (; i + kL <= N; i += kL) rank2_lanes<typename VecOf<S, kBytes>::type>(cj + i, h + i, o + i, hj, oj);
    if constexpr (kL > 4 && sizeof(S) == 4) {
      if (i + 4 <= N) {
        rank2_lanes<typename VecOf<S, 16>::type>(cj + i, h + i, o + i, hj, oj);
        i += 4;
      }
    }
    if (i < N) rank2_lanes<typename Lanes2<S>::type>(cj + i, h + i, o + i, hj, oj);  // a pair
  }
}

#if KRBMS_AVX_DISPATCH
/// packed_rank2_update in 256-bit vectors (simd.hpp): runs of four doubles
/// or eight floats. (An AVX-512 form measured no faster on the project's VM,
/// whose CPU has AVX-512: 124 against 125 ns a K-R step.)
template <class S, int N>
KRBMS_TARGET_AVX void packed_rank2_update_avx(S* g, const S* h, const S* o) noexcept {
  rank2_columns<S, N, 32>(g, h, o);
}

/// The same update and b_i = b_i + (h_i y - o_i y_o), the right-hand side's
/// update with the same loads of h and o (256-bit vectors of b; N a multiple
/// of the vector's lanes).
template <class S, int N>
KRBMS_TARGET_AVX void packed_rank2_update_rhs_avx(S* g, S* b, const S* h, const S* o, S y, S yo) noexcept {
  using V = typename VecOf<S, 32>::type;
  constexpr int kL = 32 / static_cast<int>(sizeof(S));
  static_assert(N % kL == 0, "whole vectors of b");
  packed_rank2_update_avx<S, N>(g, h, o);
#pragma GCC unroll 8
  for (int i = 0; i < N; i += kL) {
    V bv, hv, ov;
    std::memcpy(&bv, b + i, sizeof bv);
    std::memcpy(&hv, h + i, sizeof hv);
    std::memcpy(&ov, o + i, sizeof ov);
    bv = bv + (hv * y - ov * yo);
    std::memcpy(b + i, &bv, sizeof bv);
  }
}

/// h = max(W f, 0) for a column-major kR x kC matrix W in 256-bit vectors:
/// per row ((W(r,0) f_0 + W(r,1) f_1) + ...) + W(r,kC-1) f_{kC-1}, then
/// (0 > h) ? 0 : h -- the operations, in the order, of Eigen's
/// W.lazyProduct(f).cwiseMax(0) (tested bit for bit).
template <class S, int kR, int kC>
KRBMS_TARGET_AVX void reservoir_relu_avx(const S* w, const S* f, S* h) noexcept {
  using V = typename VecOf<S, 32>::type;
  constexpr int kL = 32 / static_cast<int>(sizeof(S));
  static_assert(kR % kL == 0, "whole vectors of rows");
  constexpr int kBlocks = kR / kL;
  // Column by column over all row blocks at once: each f_c broadcast once,
  // every row's sum still formed in increasing c.
  V acc[kBlocks];
#pragma GCC unroll 8
  for (int b = 0; b < kBlocks; ++b) {
    std::memcpy(&acc[b], w + b * kL, sizeof(V));
    acc[b] = acc[b] * f[0];
  }
#pragma GCC unroll 16
  for (int c = 1; c < kC; ++c) {
    const S fc = f[c];
#pragma GCC unroll 8
    for (int b = 0; b < kBlocks; ++b) {
      V x;
      std::memcpy(&x, w + c * kR + b * kL, sizeof x);
      acc[b] = x * fc + acc[b];
    }
  }
  const V zero = {};
#pragma GCC unroll 8
  for (int b = 0; b < kBlocks; ++b) {
    acc[b] = (zero > acc[b]) ? zero : acc[b];
    std::memcpy(h + b * kL, &acc[b], sizeof(V));
  }
}
#endif

/// The same update, the arithmetic of the reference per entry, in vectors,
/// fully unrolled (every offset a constant). double: aligned pairs of rows,
/// one two-lane vector each (Lanes2). float: four adjacent rows of a column,
/// one 16-byte vector (unaligned: a column starts at an even, not a fourth,
/// entry), and a last pair where a column's length is not a multiple of four:
/// half the vector operations of pairs, the same products and sums (GCC's own
/// vectorization of the loop fell back to scalar code). `g` must be 16-byte
/// aligned.
template <class S, int N>
inline void packed_rank2_update(S* g_aligned, const S* h, const S* o) noexcept {
#if defined(EIGEN_DONT_VECTORIZE)  // a scalar build (the Cortex-M4F proxy of docs/firmware.md): no SIMD
  packed_rank2_update_reference<S, N>(g_aligned, h, o);
#else
#if KRBMS_AVX_DISPATCH
  if (simd::avx()) {
    packed_rank2_update_avx<S, N>(g_aligned, h, o);
    return;
  }
#endif
  using P = PairPacked<N>;
  using V = typename Lanes2<S>::type;
  S* const g = static_cast<S*>(__builtin_assume_aligned(g_aligned, 16));
  if constexpr (sizeof(S) == 4) {
    rank2_columns<S, N, 16>(g, h, o);  // four floats a vector, then a pair
  } else {
    constexpr int kPairs = N / 2;
    V hv[kPairs], ov[kPairs];
    std::memcpy(hv, h, sizeof hv);
    std::memcpy(ov, o, sizeof ov);
    // Every pair starts at an even entry of the aligned storage: an aligned
    // vector, whose load the compiler can fold into the addition.
    static_assert(P::offset(1) % 2 == 0, "aligned pairs");
#pragma GCC unroll 16
    for (int j = 0; j < N; ++j) {
      const V hj = {h[j], h[j]}, oj = {o[j], o[j]};
      S* const cj = g + P::offset(j) - P::start(j);  // cj[i] = G(i, j)
#pragma GCC unroll 8
      for (int p = P::start(j) / 2; p < kPairs; ++p) {
        V* const pair = static_cast<V*>(__builtin_assume_aligned(cj + 2 * p, sizeof(V)));
        V c;
        std::memcpy(&c, pair, sizeof c);
        c = c + (hv[p] * hj - ov[p] * oj);
        std::memcpy(pair, &c, sizeof c);
      }
    }
  }
#endif
}

/// packed_rank2_update and b += h y - o y_o, entry by entry
/// b_i = b_i + (h_i y - o_i y_o) (Eigen's b += h * y - o * y_o, tested bit for
/// bit): with the AVX kernels in one pass over h and o.
template <class S, int N>
inline void packed_rank2_update_rhs(S* g_aligned, S* b, const S* h, const S* o, S y, S yo) noexcept {
#if KRBMS_AVX_DISPATCH
  if constexpr (N % (32 / static_cast<int>(sizeof(S))) == 0) {
    if (simd::avx()) {
      packed_rank2_update_rhs_avx<S, N>(g_aligned, b, h, o, y, yo);
      return;
    }
  }
#endif
  packed_rank2_update<S, N>(g_aligned, h, o);
  using M = Eigen::Matrix<S, N, 1>;
  Eigen::Map<M> bm(b);
  bm += Eigen::Map<const M>(h) * y - Eigen::Map<const M>(o) * yo;
}

/// Both LDL^T solves below refuse a pivot that is not positive and finite.
template <class S>
inline bool ldlt_pivot_ok(S d) noexcept {
  return d > S(0) && d <= std::numeric_limits<S>::max();
}

/// The end both LDL^T solves below share: x = L^-T D^-1 z in place
/// (L(i, j) = A(i, j) / d_j with col(j)[i] = A(i, j), rd[j] = 1 / d_j; the
/// newest x_{j+1} enters last), then w = x unless an entry is not finite.
template <class S, int N, class Col>
inline bool ldlt_back_substitute(const Col& col, S* z, const S* rd, S* w) noexcept {
#pragma GCC unroll 16
  for (int j = N - 1; j >= 0; --j) {
    const S* cj = col(j);
    S s = S(0);
#pragma GCC unroll 16
    for (int i = N - 1; i > j; --i) s += cj[i] * z[i];
    z[j] = (z[j] - s) * rd[j];
  }
  for (int i = 0; i < N; ++i)
    if (!std::isfinite(static_cast<double>(z[i]))) return false;
  for (int i = 0; i < N; ++i) w[i] = z[i];
  return true;
}

/// The right-looking form of ridge_solve_packed below (column k updates every
/// later column in turn): the same arithmetic entry by entry, so the same
/// result bit for bit (tested). The scalar build (EIGEN_DONT_VECTORIZE) uses
/// it; the tests compare against it.
template <class S, int N>
bool ridge_solve_packed_reference(const S* g_packed, S lambda, const S* b, S* w) noexcept {
  using P = PairPacked<N>;
  alignas(16) S a[P::kSize];
  for (int k = 0; k < P::kSize; ++k) a[k] = g_packed[k];
  for (int j = 0; j < N; ++j) a[P::index(j, j)] += lambda;
  S* col[N];  // col[j][i] = entry (i, j), start(j) <= i < N
  for (int j = 0; j < N; ++j) col[j] = a + P::offset(j) - P::start(j);
  S z[N];
  for (int i = 0; i < N; ++i) z[i] = b[i];
  S rd[N];  // 1 / d_k
  if (!ldlt_pivot_ok(col[0][0])) return false;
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
        if (!ldlt_pivot_ok(cj[j])) return false;
        r_next = S(1) / cj[j];
      }
    }
    const S zk = z[k] * r;
    for (int i = k + 1; i < N; ++i) z[i] -= ck[i] * zk;  // z <- L^-1 b, as an extra column
  }
  return ldlt_back_substitute<S, N>([&col](int j) -> const S* { return col[j]; }, z, rd, w);
}

/// col(k) - data() of each column of PairPacked<N>: col(k)[i] = entry (i, k).
template <int N>
struct PackedColumns {
  int at[N] = {};
  constexpr PackedColumns() noexcept {
    for (int k = 0; k < N; ++k) at[k] = PairPacked<N>::offset(k) - PairPacked<N>::start(k);
  }
};

/// Makes x opaque to the optimizer (an empty asm that may have changed it);
/// plain C++ elsewhere.
template <class T>
inline void opaque(T& x) noexcept {
#if defined(__GNUC__)
  __asm__("" : "+r"(x));
#else
  (void)x;
#endif
}

#if KRBMS_AVX_DISPATCH
/// ridge_solve_packed below with 256-bit vectors (simd.hpp), for double: each
/// column's rows in quads (rows 4q..4q+3) from its first stored row where
/// that starts a quad, else a leading pair and then quads -- half the vector
/// operations of the pairs. Every entry sees the operations of
/// ridge_solve_packed, in its order (the k updates in increasing k, the
/// column just finished last, from registers; z eliminated by column j right
/// after it), so the result is the same bit for bit (tested against the
/// right-looking reference in both SIMD modes).
template <class S, int N>
KRBMS_TARGET_AVX bool ridge_solve_packed_avx(const S* g_packed, S lambda, const S* b, S* w) noexcept {
  static_assert(sizeof(S) == 8 && N % 4 == 0, "quads of doubles");
  using P = PairPacked<N>;
  using V2 = typename VecOf<S, 16>::type;
  using V4 = typename VecOf<S, 32>::type;
  constexpr int kQuads = N / 4;
  alignas(64) S a_store[P::kSize];  // the finished columns, as in ridge_solve_packed
  S* a = a_store;
  opaque(a);
  static constexpr PackedColumns<N> kCol{};
  const auto col = [a](int k) noexcept { return a + kCol.at[k]; };
  // L(i, k) = A(i, k) / d_k as the products A(i, k) (1 / d_k) of the k loop,
  // each formed once, when column k is finished, instead of once per later
  // column j: the k loop then broadcasts L(j, k) from memory.
  alignas(64) S l_store[P::kSize];
  S* l = l_store;
  opaque(l);
  const auto lcol = [l](int k) noexcept { return l + kCol.at[k]; };
  alignas(64) S z[N];
  std::memcpy(z, b, sizeof z);
  S rd[N] = {};          // 1 / d_k
  V4 prev_q[kQuads] = {};  // column j - 1: its quads
  V2 prev_lead = {};       // and its leading pair, when it has one
  S r_prev = S(0);         // 1 / d_{j-1}
  S e_cur = S(0);          // A(j, j - 1), final
#pragma GCC unroll 16
  for (int j = 0; j < N; ++j) {
    const int r0 = P::start(j);        // the column's first stored row
    const bool lead = r0 % 4 == 2;     // rows r0, r0 + 1 as a pair, quads after them
    const int q0 = lead ? (r0 + 2) / 4 : r0 / 4;
    const S* gj = g_packed + P::offset(j) - r0;  // gj[i] = G(i, j)
    V2 acc_lead = {};
    V4 acc[kQuads] = {};
    if (lead) std::memcpy(&acc_lead, gj + r0, sizeof acc_lead);
#pragma GCC unroll 4
    for (int q = q0; q < kQuads; ++q) std::memcpy(&acc[q], gj + 4 * q, sizeof(V4));
    if (lead) acc_lead[j - r0] += lambda;
    else acc[j / 4][j % 4] += lambda;
    int k_end = j - 1;
    opaque(k_end);  // the k loop stays a loop (ridge_solve_packed)
#pragma GCC unroll 1
    for (int k = 0; k < k_end; ++k) {
      const S* ck = col(k);
      const S c = lcol(k)[j];  // ck[j] * rd[k]
      if (lead) {
        const V2 cv = {c, c};
        V2 y;
        std::memcpy(&y, ck + r0, sizeof y);
        acc_lead = acc_lead - y * cv;
      }
      const V4 cv = {c, c, c, c};
#pragma GCC unroll 4
      for (int q = q0; q < kQuads; ++q) {
        V4 y;
        std::memcpy(&y, ck + 4 * q, sizeof y);
        acc[q] = acc[q] - y * cv;
      }
    }
    // The pivot chain in scalars: d_j and A(j + 1, j) from the entries before
    // the last update (the k loop finished them earlier) and e = A(j, j - 1),
    // the scalar of the previous column -- the operations of the vector lanes
    // below (a - p c), without a broadcast and a lane extraction on the
    // chain from one pivot's division to the next.
    const auto at = [&](int i) noexcept { return lead && i < r0 + 2 ? acc_lead[i - r0] : acc[i / 4][i % 4]; };
    S d = at(j);
    S e_next = j + 1 < N ? at(j + 1) : S(0);
    if (j > 0) {  // k = j - 1 from registers. Column j - 1 starts at r0 (j odd) or
                  // r0 - 2 (j even); its quads from q0 on are this column's rows.
      V2 prev_pair = prev_lead;  // column j - 1's rows r0, r0 + 1 when this column has a lead
      if (lead && !(j & 1)) prev_pair = V2{prev_q[(r0 - 2) / 4][2], prev_q[(r0 - 2) / 4][3]};
      const S c = e_cur * r_prev;  // e_cur = A(j, j - 1)
      d = d - e_cur * c;
      if (j + 1 < N) e_next = e_next - prev_q[(j + 1) / 4][(j + 1) % 4] * c;  // A(j + 1, j - 1)
      if (lead) {
        const V2 cv = {c, c};
        acc_lead = acc_lead - prev_pair * cv;
      }
      const V4 cv = {c, c, c, c};
#pragma GCC unroll 4
      for (int q = q0; q < kQuads; ++q) acc[q] = acc[q] - prev_q[q] * cv;
    }
    e_cur = e_next;
    S* cj = col(j);
    if (lead) std::memcpy(cj + r0, &acc_lead, sizeof acc_lead);
#pragma GCC unroll 4
    for (int q = q0; q < kQuads; ++q) std::memcpy(cj + 4 * q, &acc[q], sizeof(V4));
    if (!ldlt_pivot_ok(d)) return false;
    const S r = S(1) / d;
    rd[j] = r;
    r_prev = r;
    {
      S* lj = lcol(j);
      if (lead) {
        const V2 rv = {r, r};
        const V2 x = acc_lead * rv;
        std::memcpy(lj + r0, &x, sizeof x);
      }
      const V4 rv = {r, r, r, r};
#pragma GCC unroll 4
      for (int q = q0; q < kQuads; ++q) {
        const V4 x = acc[q] * rv;
        std::memcpy(lj + 4 * q, &x, sizeof x);
      }
    }
    prev_lead = acc_lead;
#pragma GCC unroll 4
    for (int q = q0; q < kQuads; ++q) prev_q[q] = acc[q];
    const S zj = z[j] * r;  // z[i] -= A(i, j) z[j] / d_j, i > j
    if (!(j & 1) && j + 1 < N) z[j + 1] -= (lead ? acc_lead[1] : acc[j / 4][1]) * zj;
    int qz = q0;  // the rows from r0 + 2 on
    if (!lead && r0 + 2 < N) {  // rows r0 + 2, r0 + 3: the upper half of this column's first quad
      const V2 zv = {zj, zj};
      const V2 ah = {acc[q0][2], acc[q0][3]};
      sub_product_lanes(z + r0 + 2, ah, zv);
      qz = q0 + 1;
    }
    const V4 zv = {zj, zj, zj, zj};
#pragma GCC unroll 4
    for (int q = qz; q < kQuads; ++q) sub_product_lanes(z + 4 * q, acc[q], zv);
  }
  return ldlt_back_substitute<S, N>(col, z, rd, w);
}
#endif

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
/// and the refit is on the controller's step path.
///
/// Left-looking: column j is loaded once into registers (aligned pairs of
/// rows, each pair one two-lane vector), receives the updates
/// A(i, j) -= A(i, k) L(j, k) of every finished column k < j in increasing k,
/// is stored once, and its pivot's reciprocal is taken; b is eliminated by
/// column j right after (z <- L^-1 b). Every entry sees the same operations
/// in the same order as in the right-looking ridge_solve_packed_reference, so
/// the result is the same bit for bit; what changes is the work around them:
/// no copy of G, no load or store of the column being updated inside the
/// k loop, one vector operation per pair (the right-looking loops spent about
/// half the refit's instructions on loads, stores and loop control). The
/// j loop is unrolled (the pair count of each column a constant), the k loop
/// not (a fully unrolled factorization is about 4000 instructions of
/// straight-line code, front-end bound and slower).
template <class S, int N>
bool ridge_solve_packed(const S* g_packed, S lambda, const S* b, S* w) noexcept {
#if defined(EIGEN_DONT_VECTORIZE)  // a scalar build (the Cortex-M4F proxy of docs/firmware.md)
  return ridge_solve_packed_reference<S, N>(g_packed, lambda, b, w);
#else
#if KRBMS_AVX_DISPATCH
  if constexpr (sizeof(S) == 8 && N % 4 == 0) {
    if (simd::avx()) return ridge_solve_packed_avx<S, N>(g_packed, lambda, b, w);
  }
#endif
  using P = PairPacked<N>;
  using V = typename Lanes2<S>::type;
  constexpr int kPairs = N / 2;
  alignas(16) S a_store[P::kSize];  // the finished columns, A(i, k) = L(i, k) d_k; col(k)[i] = A(i, k)
  // Hidden from the optimizer (an empty asm that "may change" the pointer),
  // so that the unrolled j loop keeps the finished columns in memory instead
  // of promoting all 144 entries to registers and spilling them.
  S* a = a_store;
  opaque(a);
  static constexpr PackedColumns<N> kCol{};
  const auto col = [a](int k) noexcept { return a + kCol.at[k]; };
  alignas(16) S z[N];
  std::memcpy(z, b, sizeof z);
  S rd[N] = {};  // 1 / d_k
  V prev[kPairs] = {};  // column j - 1
  S r_prev = S(0);      // 1 / d_{j-1}
#pragma GCC unroll 16
  for (int j = 0; j < N; ++j) {
    const int p0 = P::start(j) / 2;
    V acc[kPairs];
    const S* gj = g_packed + P::offset(j) - P::start(j);
#pragma GCC unroll 8
    for (int p = p0; p < kPairs; ++p) std::memcpy(&acc[p], gj + 2 * p, sizeof(V));
    acc[j / 2][j & 1] += lambda;
    int k_end = j - 1;
    opaque(k_end);  // the k loop stays a loop: see above
    for (int k = 0; k < k_end; ++k) {
      const S* ck = col(k);
      const S c = ck[j] * rd[k];
      const V cv = {c, c};
#pragma GCC unroll 8
      for (int p = p0; p < kPairs; ++p) {
        V y;
        std::memcpy(&y, ck + 2 * p, sizeof y);
        acc[p] = acc[p] - y * cv;
      }
    }
    if (j > 0) {  // k = j - 1, the column just finished, from registers: the critical path
      const S c = prev[j / 2][j & 1] * r_prev;
      const V cv = {c, c};
#pragma GCC unroll 8
      for (int p = p0; p < kPairs; ++p) acc[p] = acc[p] - prev[p] * cv;
    }
    S* cj = col(j);
#pragma GCC unroll 8
    for (int p = p0; p < kPairs; ++p) std::memcpy(cj + 2 * p, &acc[p], sizeof(V));
    const S d = acc[j / 2][j & 1];
    if (!ldlt_pivot_ok(d)) return false;
    const S r = S(1) / d;
    rd[j] = r;
    r_prev = r;
#pragma GCC unroll 8
    for (int p = p0; p < kPairs; ++p) prev[p] = acc[p];
    const S zj = z[j] * r;  // z[i] -= A(i, j) z[j] / d_j, i > j
    if (!(j & 1) && j + 1 < N) z[j + 1] -= acc[j / 2][1] * zj;
    const V zv = {zj, zj};
#pragma GCC unroll 8
    for (int p = j / 2 + 1; p < kPairs; ++p) sub_product_lanes(z + 2 * p, acc[p], zv);
  }
  return ldlt_back_substitute<S, N>(col, z, rd, w);
#endif
}

}  // namespace krbms
