"""Hand-written C for pieces of the compiled backward step, rounding exactly like their SX.

CasADi generates straight-line scalar C from an SX Function: gcc cannot vectorise it, and its
compile time grows with the number of instructions. A :class:`Kernel` is the same computation
written as C loops over the columns of the (column-major) matrices: every output element is
computed by the same floating-point operations in the same order as in the SX expression it
replaces (CasADi's sparse product accumulates Σₖ x_ik y_kj in ascending k starting from the
first product; ``gram`` and ``dot`` likewise), and only the loops over *independent* outputs are
vectorised, so, compiled without fused multiply-adds, the result is bit for bit the SX
Function's (tested). Products with structural zeros of a sparse factor are skipped, as SX
skips them; a constant entry is multiplied as SX multiplies it (x·1 = x and 0 + x = x are
exact in IEEE arithmetic, so SX's simplifications do not change a value).

:func:`propagate_kernel` is :func:`~.riccati.propagate` (Zᵢ⁻ = Cᵢ + FᵀZᵢF, ζᵢ⁻ = cᵢ + Fᵀ(ζᵢ + Zᵢβ))
for every player, the largest piece of the unicycle games' step (N of its n³-sized products).
:func:`backward_loop_kernel` is the backward pass's loop over the knots, calling the compiled
pieces of the step (it does no arithmetic). Only a piece whose SX inputs are plain symbols can
be replaced exactly: SX folds constants across expressions ((0.1x)·0.1 becomes 0.01x), so a
kernel that took over, say, ZᵢB from ``gains_step`` would round differently with Euler
Jacobians, whose B is constant.
"""

from __future__ import annotations

from typing import NamedTuple

import casadi as ca

from ..compiled import Kernel, c_name


def _ints(values) -> str:
    return "{" + ", ".join(str(int(v)) for v in values) + "}" if len(values) else "{0}"


def _reals(values) -> str:
    return "{" + ", ".join(repr(float(v)) for v in values) + "}" if len(values) else "{0}"


def _dense(rows: int, cols: int = 1) -> ca.Sparsity:
    return ca.Sparsity.dense(rows, cols)


class _Factor(NamedTuple):
    """A sparse matrix M of constants and free symbols as C: its pattern, its constants and
    where each free symbol is in the input vector (in M's nonzero order, as
    :func:`~.problem.structured_symbol` makes it)."""

    prefix: str
    n_free: int
    declarations: str
    colind: tuple
    row: tuple

    def load(self, values: str) -> str:
        """C filling the nonzeros {prefix}_nz of M from the free values ``values``."""
        p = self.prefix
        return (f"  for (k = 0; k < {p}_nnz; ++k) {p}_nz[k] = {p}_free[k] >= 0 ? "
                f"{values}[{p}_free[k]] : {p}_const[k];\n")

    def right_product(self, out: str, X: str, rows: str, zero: str = "0") -> str:
        """C for out = X M (X: ``rows`` (a C expression) entries per column, dense,
        column-major; out dense), each entry Σₖ X_ik M_kj over M's nonzeros in ascending k from
        the first product, as SX does (one loop over the rows per nonzero, M's pattern written
        out)."""
        p, lines = self.prefix, []
        for j in range(len(self.colind) - 1):
            col = f"{out}[i + {rows} * {j}]"
            nz = range(self.colind[j], self.colind[j + 1])
            if not nz:
                lines.append(f"for (i = 0; i < {rows}; ++i) {col} = {zero};")
            for t, kk in enumerate(nz):
                op = "=" if t == 0 else "+="
                lines.append(f"for (i = 0; i < {rows}; ++i) {col} {op} "
                             f"{X}[i + {rows} * {self.row[kk]}] * {p}_nz[{kk}];")
        return "".join(f"    {line}\n" for line in lines)


def _factor(prefix: str, M: ca.SX) -> _Factor:
    sp = M.sparsity()
    free, const, n_free = [], [], 0
    for k in range(sp.nnz()):
        e = M.nz[k]
        if e.is_constant():
            free.append(-1), const.append(float(ca.DM(e)))
        else:
            free.append(n_free), const.append(0.0)
            n_free += 1
    size = max(sp.nnz(), 1)
    return _Factor(prefix, n_free, f"""#define {prefix}_nnz {sp.nnz()}
#define {prefix}_ncol {sp.size2()}
static const casadi_int {prefix}_colind[{sp.size2() + 1}] = {_ints(sp.colind())};
static const casadi_int {prefix}_row[{size}] = {_ints(sp.row())};
static const casadi_int {prefix}_free[{size}] = {_ints(free)};
static const casadi_real {prefix}_const[{size}] = {_reals(const)};
""", tuple(sp.colind()), tuple(sp.row()))


def _inputs(count: int, size: int) -> tuple[str, str]:
    """Declarations and C reading ``count`` inputs into in[k] (a null input reads zeros)."""
    return (f"static const casadi_real k_zeros[{max(size, 1)}] = {{0}};\n",
            f"  const casadi_real *in[{count}];\n"
            f"  for (k = 0; k < {count}; ++k) in[k] = arg[k] ? arg[k] : k_zeros;\n")


_ZERO4 = "(kv4) {0, 0, 0, 0}"


def propagate_kernel(name: str, A: ca.SX, m: int, N: int) -> Kernel:
    """Kernel of :func:`~.riccati.propagate` for every player i = 1..N at once:
    ``(Z, ZB, ζ, a, Fᵀ, β, Pᵀ, C, c) → (Z⁻, ζ⁻)`` with Zᵢ⁻ = Cᵢ + gram(F, ZᵢA − (ZᵢB)P) and
    ζᵢ⁻ = cᵢ + Fᵀ(ζᵢ + Zᵢβ); Z, ZB, C are the players' blocks side by side (n × N·n, n × N·m,
    n × N·n), ζ and c their columns. A (n × n, SX) has constant entries and free symbols ``a``."""
    n = A.shape[0]
    fa = _factor("a", A)
    decl, read = _inputs(9, max(N * n * n, N * n * m, fa.n_free))
    body = f"""
  casadi_int i, j, k, kk, p, q, jb, kb, c2, rb;
  casadi_real a_nz[a_nnz > 0 ? a_nnz : 1];
  /* local copies with every column padded to KP rows (zeros), so columns are whole vectors */
  casadi_real Fp[KP * KN] KALIGN, Zl[KP * KN] KALIGN, ZBl[KP * KM] KALIGN, ZF[KP * KP] KALIGN;
  casadi_real v[KP] KALIGN, g[KP] KALIGN;
{_OUTPUT_COPIES}  kv4 *ZFv = (kv4 *) ZF, *vv = (kv4 *) v, *gv = (kv4 *) g;
  const kv4 *Fv = (const kv4 *) Fp, *Zv = (const kv4 *) Zl, *ZBv = (const kv4 *) ZBl;
  const casadi_real *Ft, *beta, *Pt;
{read}  Ft = in[4]; beta = in[5]; Pt = in[6];
{fa.load("in[3]")}  for (k = 0; k < KP * KN; ++k) Fp[k] = Zl[k] = 0;
  for (k = 0; k < KP * KM; ++k) ZBl[k] = 0;
  for (k = 0; k < KP * KP; ++k) ZF[k] = 0;
  for (i = 0; i < KN; ++i)
    for (j = 0; j < KN; ++j) Fp[j + KP * i] = Ft[j + KN * i];  /* Fp[j + KP i] = F_ij */
{_value_copies()}{_value_times_closed_loop(fa, "ZF = Z A - (ZB) P")}\
    /* Z- = C + gram(F, ZF): (F' ZF)_jk = sum_i F_ij ZF_ik for j <= k, in 4 x 4 blocks */
    for (jb = 0; jb < KN; jb += 4)
      for (kb = jb; kb < KN; kb += 4) {{
        kv4 acc[4];
        for (c2 = 0; c2 < 4; ++c2) acc[c2] = Fv[jb / 4] * ZF[KP * (kb + c2)];
        for (i = 1; i < KN; ++i)
          for (c2 = 0; c2 < 4; ++c2) acc[c2] += Fv[jb / 4 + KB * i] * ZF[i + KP * (kb + c2)];
        for (c2 = 0; c2 < 4 && kb + c2 < KN; ++c2)
          for (q = 0; q < 4 && jb + q <= kb + c2; ++q) {{
            k = kb + c2;
            j = jb + q;
            Zp[j + KN * k] = C[j + KN * k] + acc[c2][q];
            Zp[k + KN * j] = C[k + KN * j] + acc[c2][q];
          }}
      }}
    /* zeta- = c + F' (zeta + Z beta) */
{_value_plus_value_times_beta()}    for (rb = 0; rb < KB; ++rb) {{
      kv4 s = Fv[rb] * v[0];
      for (i = 1; i < KN; ++i) s += Fv[rb + KB * i] * v[i];
      gv[rb] = s;
    }}
    for (j = 0; j < KN; ++j) zp[j] = c[j] + g[j];
  }}
{_RESULTS}"""
    return _propagate(name, n, m, N, fa, decl, body)


def open_loop_propagate_kernel(name: str, A: ca.SX, m: int, N: int) -> Kernel:
    """Kernel of :func:`~.open_loop.open_loop_propagate` for every player i = 1..N at once, in
    the signature of :func:`propagate_kernel` (Fᵀ is not read): Mᵢ⁻ = Cᵢ + Aᵀ(MᵢA − (MᵢB)P) and
    mᵢ⁻ = cᵢ + Aᵀ(mᵢ + Mᵢβ). (AᵀD)ᵢⱼ = Σₖ AₖᵢDₖⱼ is formed as the right product Dᵀ A, column by
    column over A's nonzeros in ascending k, as SX sums it."""
    n = A.shape[0]
    fa = _factor("a", A)
    decl, read = _inputs(9, max(N * n * n, N * n * m, fa.n_free))
    body = f"""
  casadi_int i, j, k, kk, p, rb;
  casadi_real a_nz[a_nnz > 0 ? a_nnz : 1];
  /* local copies with every column padded to KP rows (zeros), so columns are whole vectors */
  casadi_real Zl[KP * KN] KALIGN, ZBl[KP * KM] KALIGN, ZF[KP * KP] KALIGN, DT[KP * KP] KALIGN;
  casadi_real E[KP * KP] KALIGN, v[KP] KALIGN;
{_OUTPUT_COPIES}  kv4 *ZFv = (kv4 *) ZF, *Ev = (kv4 *) E, *vv = (kv4 *) v;
  const kv4 *Zv = (const kv4 *) Zl, *ZBv = (const kv4 *) ZBl, *DTv = (const kv4 *) DT;
  const casadi_real *beta, *Pt;
{read}  beta = in[5]; Pt = in[6];
{fa.load("in[3]")}  for (k = 0; k < KP * KN; ++k) Zl[k] = 0;
  for (k = 0; k < KP * KM; ++k) ZBl[k] = 0;
  for (k = 0; k < KP * KP; ++k) ZF[k] = DT[k] = 0;
{_value_copies()}{_value_times_closed_loop(fa, "D = M A - (MB) P")}\
    /* M- = C + A' D = C + (D' A)': E = D' A, columns over A's nonzeros in ascending k */
    for (j = 0; j < KN; ++j)
      for (i = 0; i < KN; ++i) DT[j + KP * i] = ZF[i + KP * j];
{fa.right_product("Ev", "DTv", "KB", _ZERO4)}    for (j = 0; j < KN; ++j)
      for (i = 0; i < KN; ++i) Zp[i + KN * j] = C[i + KN * j] + E[j + KP * i];
    /* m- = c + A' (m + M beta): (A' v)_i over column i's nonzeros of A in ascending k */
{_value_plus_value_times_beta()}    for (i = 0; i < KN; ++i) {{
      casadi_real s = 0;
      for (kk = a_colind[i]; kk < a_colind[i + 1]; ++kk)
        s = kk == a_colind[i] ? a_nz[kk] * v[a_row[kk]] : s + a_nz[kk] * v[a_row[kk]];
      zp[i] = c[i] + s;
    }}
  }}
{_RESULTS}"""
    return _propagate(name, n, m, N, fa, decl, body)


#: the propagate kernels' output buffers (the results are copied at the end: res may alias an input)
_OUTPUT_COPIES = ("  casadi_real Zo[KN * KN * KPL], zo[KN * KPL];  /* copied to res at the end: "
                  "res may alias an input */\n")
_RESULTS = """  if (res[0]) for (k = 0; k < KN * KN * KPL; ++k) res[0][k] = Zo[k];
  if (res[1]) for (k = 0; k < KN * KPL; ++k) res[1][k] = zo[k];"""


def _value_copies() -> str:
    """C opening the loop over the players p: pointers to p's blocks, Z and ZB copied padded."""
    return """  for (p = 0; p < KPL; ++p) {
    const casadi_real *Z = in[0] + KN * KN * p, *ZB = in[1] + KN * KM * p, *zeta = in[2] + KN * p;
    const casadi_real *C = in[7] + KN * KN * p, *c = in[8] + KN * p;
    casadi_real *Zp = Zo + KN * KN * p, *zp = zo + KN * p;
    for (k = 0; k < KN; ++k)
      for (i = 0; i < KN; ++i) Zl[i + KP * k] = Z[i + KN * k];
    for (k = 0; k < KM; ++k)
      for (i = 0; i < KN; ++i) ZBl[i + KP * k] = ZB[i + KN * k];
"""


def _value_times_closed_loop(fa: _Factor, comment: str) -> str:
    """C for ZF = Z A − (ZB) P (the value times F = A − BP, as SX orders it), after a comment."""
    return (f"    /* {comment}, 4 rows at a time (sums in ascending k, from the first product) */\n"
            + fa.right_product("ZFv", "Zv", "KB", _ZERO4)) + """    for (j = 0; j < KN; ++j)
      for (rb = 0; rb < KB; ++rb) {
        kv4 s = ZBv[rb] * Pt[j];
        for (k = 1; k < KM; ++k) s += ZBv[rb + KB * k] * Pt[j + KN * k];
        ZFv[rb + KB * j] = ZFv[rb + KB * j] - s;
      }
"""


def _value_plus_value_times_beta() -> str:
    """C for v = ζ + Zβ (Zβ 4 rows at a time, in ascending k)."""
    return """    for (rb = 0; rb < KB; ++rb) {
      kv4 s = Zv[rb] * beta[0];
      for (k = 1; k < KN; ++k) s += Zv[rb + KB * k] * beta[k];
      vv[rb] = s;
    }
    for (i = 0; i < KN; ++i) v[i] = zeta[i] + v[i];
"""


def _propagate(name: str, n: int, m: int, N: int, fa: _Factor, decl: str, body: str) -> Kernel:
    """A propagate kernel of the signature (Z, ZB, ζ, a, Fᵀ, β, Pᵀ, C, c) → (Z⁻, ζ⁻)."""
    sparsity_in = [_dense(n, N * n), _dense(n, N * m), _dense(n, N), _dense(fa.n_free),
                   _dense(n, n), _dense(n), _dense(n, m), _dense(n, N * n), _dense(n, N)]
    return Kernel(name, sparsity_in, [_dense(n, N * n), _dense(n, N)],
                  f"#define KN {n}\n#define KM {m}\n#define KPL {N}\n#define KP {(n + 3) // 4 * 4}\n"
                  "#define KB (KP / 4)\n#define KALIGN __attribute__((aligned(32)))\n"
                  "typedef casadi_real kv4 __attribute__((vector_size(32)));  /* 4 lanes */\n"
                  + fa.declarations + decl, body)


def _work(f) -> tuple[int, int, int, int]:
    """(sz_arg, sz_res, sz_iw, sz_w) of a Function or Kernel."""
    if isinstance(f, Kernel):
        return f.work or (len(f.sparsity_in), len(f.sparsity_out), 0, 0)
    return f.sz_arg(), f.sz_res(), f.sz_iw(), f.sz_w()


def _nnz_out(f) -> list[int]:
    if isinstance(f, Kernel):
        return [sp.nnz() for sp in f.sparsity_out]
    return [f.nnz_out(i) for i in range(f.n_out())]


def backward_loop_kernel(name: str, sizes: tuple[int, int, int, int, int], lq, gains, propagate,
                         terminal) -> Kernel:
    """The backward pass ``(X, U, Pm, κ, ε) → (Pᵀ, α)`` as a C loop over the knots
    t = T−1, …, 0 calling the step's compiled pieces (linked into the same library): ``terminal``
    (x_T, κ, ε) → (Z_T, ζ_T); then per knot ``lq`` (x_t, u_t, p_t, κ, ε) → the LQ data,
    ``gains`` (Z, ζ, data) → (Pₜᵀ, αₜ, Fᵀ, β, ZB, C, c) written into the outputs, and
    ``propagate`` → (Z, ζ) of the knot before. It is what ``mapaccum`` of the step computes,
    call for call, without copying the value matrices between the calls. ``sizes`` =
    (n, m, T, n_p, n_κ), with N·n value columns."""
    n, m, T, n_p, n_k = sizes
    lq_out, gains_out = _nnz_out(lq), _nnz_out(gains)
    nZ, nz = _nnz_out(propagate)
    parts = (lq, gains, propagate, terminal)
    works = [_work(f) for f in parts]
    lq_offsets = [sum(lq_out[:k]) for k in range(len(lq_out) + 1)]
    g_offsets = [sum(gains_out[:k]) for k in range(len(gains_out) + 1)]
    # w: Z[2], ζ[2], the LQ data, gains' outputs (Pᵀ, α only when the caller drops them), callee w
    w_Z, w_z, w_lq = 0, 2 * nZ, 2 * nZ + 2 * nz
    w_g = w_lq + lq_offsets[-1]
    w_callee = w_g + g_offsets[-1]
    work = (5 + max(w[0] for w in works), 2 + max(w[1] for w in works),
            max(w[2] for w in works), w_callee + max(w[3] for w in works))
    decl = "".join(f"int {c_name(f)}(const casadi_real** arg, casadi_real** res, casadi_int* iw, "
                   f"casadi_real* w, int mem);\n" for f in parts)
    decl += f"static const casadi_real k_zeros[{max(n * (T + 1), m * T, n_p * T, n_k, 2, 1)}] = {{0}};\n"
    lq_res = "".join(f"    r[{k}] = lqv + {lq_offsets[k]};\n" for k in range(len(lq_out)))
    g_arg = "".join(f"    a[{2 + k}] = lqv + {lq_offsets[k]};\n" for k in range(len(lq_out)))
    g_res = "".join(f"    r[{k}] = g + {g_offsets[k]};\n" for k in range(2, len(gains_out)))
    body = f"""
  casadi_int t, k, cur = 0;
  const casadi_real *in[5], **a = arg + 5;
  casadi_real **r = res + 2, *Z[2], *z[2], *lqv = w + {w_lq}, *g = w + {w_g}, *wc = w + {w_callee};
  for (k = 0; k < 5; ++k) in[k] = arg[k] ? arg[k] : k_zeros;
  Z[0] = w + {w_Z}; Z[1] = w + {w_Z + nZ}; z[0] = w + {w_z}; z[1] = w + {w_z + nz};
  a[0] = in[0] + {n * T}; a[1] = in[3]; a[2] = in[4];
  r[0] = Z[0]; r[1] = z[0];
  if ({c_name(terminal)}(a, r, iw, wc, 0)) return 1;
  for (t = {T - 1}; t >= 0; --t) {{
    casadi_real *Pt = res[0] ? res[0] + {n * m} * t : g + {g_offsets[0]};
    casadi_real *alpha = res[1] ? res[1] + {m} * t : g + {g_offsets[1]};
    a[0] = in[0] + {n} * t; a[1] = in[1] + {m} * t; a[2] = in[2] + {n_p} * t; a[3] = in[3];
    a[4] = in[4];
{lq_res}    if ({c_name(lq)}(a, r, iw, wc, 0)) return 1;
    a[0] = Z[cur]; a[1] = z[cur];
{g_arg}    r[0] = Pt; r[1] = alpha;
{g_res}    if ({c_name(gains)}(a, r, iw, wc, 0)) return 1;
    a[0] = Z[cur]; a[1] = g + {g_offsets[4]}; a[2] = z[cur]; a[3] = lqv; a[4] = g + {g_offsets[2]};
    a[5] = g + {g_offsets[3]}; a[6] = Pt; a[7] = g + {g_offsets[5]}; a[8] = g + {g_offsets[6]};
    r[0] = Z[1 - cur]; r[1] = z[1 - cur];
    if ({c_name(propagate)}(a, r, iw, wc, 0)) return 1;
    cur = 1 - cur;
  }}"""
    return Kernel(name, [_dense(n, T + 1), _dense(m, T), _dense(n_p, T), _dense(n_k), _dense(2)],
                  [_dense(n, T * m), _dense(m, T)], decl, body, work)
