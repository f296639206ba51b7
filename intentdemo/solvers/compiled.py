"""Calling CasADi Functions on numpy arrays in place, optionally as C code compiled once.

* :class:`Evaluator` binds a Function's inputs and outputs to numpy memory (``Function.buffer``):
  no numpy ↔ DM conversion (≈50 ns per number), about 2 µs of Python per argument. The arrays
  must be float64, C-contiguous and of the Function's (dense) sizes: a numpy array (T, a, b) in
  C order is the CasADi matrix b × (T·a) whose t-th block is the transpose of the numpy slice [t].
* :func:`compile_function` generates C for a Function, compiles it with the C compiler
  (``$CC``, default gcc) into a shared library cached on disk under
  ``$INTENTDEMO_CACHE`` (default ``~/.cache/intentdemo``), keyed by a hash of the source and
  flags, and loads it as an external Function: a second run does not recompile.
  :func:`compile_library` does it for several Functions and hand-written :class:`Kernel` s,
  each its own object file. The files land atomically and are compiled under a lock shared by
  every process (:mod:`~intentdemo.io.build_cache`): two processes never compile one source.

Compilation is optional (a problem's ``jit``; ``INTENTDEMO_JIT`` in the environment for every
problem that does not say, :func:`jit_default`); the default path needs no compiler and
evaluates the same Functions in CasADi's virtual machine. ``jit=True`` compiles (or loads) a
map before its first call; ``jit=BACKGROUND`` (:data:`BACKGROUND`, what the commands use when
a compiler is on PATH) runs it interpreted, times it, and once it is hot loads its library from
the cache or compiles it on a background thread, switching to it when it is ready
(:class:`Evaluator`): a first run does not wait for the compiler, and compiles only what it uses.
The compiled code rounds like the virtual machine, so every mode gives the same results.
"""

from __future__ import annotations

import hashlib
import logging
import os
import platform
import re
import threading
import time
from pathlib import Path
from typing import Callable, NamedTuple, Sequence

import casadi as ca
import numpy as np

from ..io.build_cache import (Job, cache_dir, compiler, compiler_available, in_background,
                              run_jobs)

#: -O2 with the host's vector units: 1.2× faster than -O1 on the unicycle backward pass and as
#: fast as -O3, which compiles slower. No fused multiply-adds (-ffp-contract=off) and no
#: -ffast-math: the compiled code then rounds exactly like CasADi's virtual machine, so the fast
#: path reproduces the default bit for bit even on path-sensitive solves.
FLAGS = ("-O2", "-march=native", "-ffp-contract=off", "-fPIC")
#: ``fast_math=True`` (opt-in): fused multiply-adds and no errno from the math functions. Faster
#: on CasADi's scalar code (1.2× on the backward pass before its kernel; within noise of the
#: default now on the unicycle game), but the last digits differ from the default's, and on a
#: loosely converged, path-sensitive solve those differences grow (1e-3 in the unicycle
#: benchmark's costs at tolerance 0.1; tight fixed points agree to solver tolerance).
FAST_FLAGS = ("-O2", "-march=native", "-ffp-contract=fast", "-fno-math-errno", "-fPIC")


#: Added by :func:`compile_library` (the backward pass's pieces, the Riccati recursion): gcc's
#: priority-based register allocation and no second scheduling pass. They do not change the
#: arithmetic; on the unicycle game they cut the pieces' compiler CPU by 15–20 % (2.4 → 1.9 s)
#: and the pass by 5 % (0.219 → 0.206 ms; Euler Jacobians 0.183 → 0.173 ms).
PIECE_FLAGS = ("-fira-algorithm=priority", "-fno-schedule-insns2")



class Kernel(NamedTuple):
    """A CasADi-callable C function: its name, the sparsity of each input and output, and the
    C body of ``int f(const double** arg, double** res, ...)`` (reading ``arg[i]``, writing
    ``res[i]``, all dense column-major; it returns 0) with the declarations it needs."""

    name: str
    sparsity_in: Sequence[ca.Sparsity]
    sparsity_out: Sequence[ca.Sparsity]
    declarations: str
    body: str
    #: the work it needs: (sz_arg, sz_res, sz_iw, sz_w) as CasADi counts them (None: its own
    #: inputs and outputs, no work vectors)
    work: tuple[int, int, int, int] | None = None

    def source(self) -> str:
        """The C source: CasADi's generated interface of a Function with these inputs and
        outputs (names, sparsities, work sizes, reference counting) around the kernel's body."""
        f = ca.Function(self.name, [ca.SX.sym(f"i{k}", sp) for k, sp in enumerate(self.sparsity_in)],
                        [ca.SX.zeros(sp) for sp in self.sparsity_out])
        cg = ca.CodeGenerator(f"{self.name}.c", {"with_header": False})
        cg.add(f)
        code = cg.dump()
        head = re.search(r"static int casadi_f0\(const casadi_real\*\* arg, casadi_real\*\* res, "
                         r"casadi_int\* iw, casadi_real\* w, int mem\) \{\n", code)
        end = code.index("\n}\n", head.end())
        code = (code[:head.start()] + self.declarations + "\n" + code[head.start():head.end()]
                + self.body + "\n  return 0;" + code[end:])
        if self.work is not None:
            for what, size in zip(("arg", "res", "iw", "w"), self.work):
                code = re.sub(rf"(\*sz_{what} = )\d+", rf"\g<1>{size}", code)
        return code


def c_name(f) -> str:
    """The C name of a Function or Kernel."""
    return f.name if isinstance(f, Kernel) else f.name()


#: ``jit`` of a problem (besides True and False): interpreted until the map is hot, then compiled
#: in the background and switched to when ready (:class:`Evaluator`); the same results.
BACKGROUND = "background"
_process_default: list = [False]


def jit_default():
    """Whether problems compile by default: ``$INTENTDEMO_JIT`` — '' or '0': no; 'background':
    :data:`BACKGROUND`; anything else: yes (before the first call). Unset: this process's
    default (:func:`set_jit_default`; the commands set :data:`BACKGROUND`), else no."""
    value = os.environ.get("INTENTDEMO_JIT")
    if value is None:
        return _process_default[0]
    return False if value in ("", "0") else BACKGROUND if value == BACKGROUND else True


def set_jit_default(jit):
    """Set this process's :func:`jit_default` where ``$INTENTDEMO_JIT`` is unset; the previous."""
    previous, _process_default[0] = _process_default[0], jit
    return previous


class Plan:
    """How the compiled form of a map is made: the library of the external Function ``name``,
    named by a hash of what it is compiled from (:func:`_identity`: the serialised Functions,
    flags, and this module's code, so that finding it in the cache generates no C), and
    ``jobs()``, its compiler jobs (each its own process; generated only to be compiled)."""

    def __init__(self, name: str, library: Path, jobs: Callable[[], tuple[Job, ...]]):
        self.name, self.library, self._make = name, library, jobs
        self._jobs = None

    def jobs(self) -> tuple[Job, ...]:
        if self._jobs is None:
            self._jobs = self._make()
        return self._jobs

    def ready(self) -> bool:
        """Whether the library is in the disk cache."""
        return self.library.is_file()

    def compile_seconds(self) -> float:
        """The compiler CPU its missing files need, estimated from their sources' sizes
        (:data:`COMPILE_SECONDS_PER_BYTE`)."""
        return COMPILE_SECONDS_PER_BYTE * sum(len(job.source or "") for job in self.jobs()
                                              if not job.target.is_file())

    def build(self) -> Path:
        """Compile what is missing (objects in parallel, then the link; waiting for files
        another process is compiling); the library."""
        if not self.ready():
            *objects, link = self.jobs()
            run_jobs(objects)
            run_jobs([link])
        return self.library

    def load(self) -> ca.Function:
        return ca.external(self.name, str(self.library))


#: Compiler CPU per byte of generated C at -O2 (measured on this machine's chunks of 4000
#: statements, 40–130 kB: 1.9–2.1 s per 100 kB at load 12, about 1.5 on a quieter machine; it
#: grows faster than linearly beyond the chunks' size).
COMPILE_SECONDS_PER_BYTE = 1.5e-5
_CODE = hashlib.sha256(Path(__file__).read_bytes()).hexdigest()   # how C is made from Functions


def _identity(functions, flags) -> str:
    """A hash of what a library is compiled from: the Functions serialised (a Kernel's source),
    the flags, compiler, CasADi version, host and this module's code (which generates and
    rewrites the C)."""
    parts = [f.source() if isinstance(f, Kernel) else f.serialize() for f in functions]
    return _key("\0".join(parts), flags, _CODE)


def _c_identifier(f: ca.Function | Kernel) -> str:
    return c_name(f) if isinstance(f, Kernel) else re.sub(r"\W", "_", f.name())


def function_plan(f: ca.Function, fast_math: bool = False) -> Plan:
    """The plan of ``f`` as one compiled file (:func:`compile_function`)."""
    flags = _flags(fast_math)
    name = _c_identifier(f)
    so = cache_dir() / f"{name}_{_identity([f], flags)}.so"

    def jobs():
        return (Job(name, _source(f)[1], so, (*flags, "-shared", "-Wl,-Bsymbolic")),)
    return Plan(name, so, jobs)


def library_plan(functions: Sequence[ca.Function | Kernel], fast_math: bool = False) -> Plan:
    """The plan of the last of ``functions`` in one library with the others
    (:func:`compile_library`): an object file per Function, Kernel and chunk (each under a hash
    of its own source: libraries share what they have in common), then the link."""
    flags = (*_flags(fast_math), *PIECE_FLAGS)
    name = _c_identifier(functions[-1])
    so = cache_dir() / f"{name}_{_identity(functions, flags)}.so"

    def jobs():
        out = []
        for f in functions:
            products = False
            f, source = _source(f)
            unit_name = c_name(f)
            own, units = flags, [(unit_name, source)]
            if isinstance(f, Kernel):
                own = _kernel_flags(flags)
            else:
                source, products = _vector_products(_unchecked(source))
                # an MX Function's file with products compiles at -O3: its callees' SX bodies
                # go to files of their own (-O2), so that only its loops meet the slower optimiser
                source, chunks = _chunked(unit_name, source,
                                          SEPARATE_STATEMENTS if products else None)
                units = [(unit_name, source), *chunks]
            for unit, text in units:
                unit_flags = _kernel_flags(own) if unit == unit_name and products else own
                out.append(Job(unit, text, cache_dir() / f"{unit}_{_key(text, unit_flags)}.o",
                               (*unit_flags, "-c")))
        objects = tuple(job.target for job in out)
        return (*out, Job(name, None, so, (*flags, "-shared", "-Wl,-Bsymbolic"), objects))
    return Plan(name, so, jobs)


def compile_function(f: ca.Function, fast_math: bool = False) -> ca.Function:
    """``f`` as compiled C code (a CasADi external), built once and cached on disk."""
    plan = function_plan(f, fast_math)
    plan.build()
    return plan.load()


def compile_library(functions: Sequence[ca.Function | Kernel], fast_math: bool = False
                    ) -> ca.Function:
    """The last of ``functions`` as compiled C code (a CasADi external) in one library with
    the others, which it calls. Each Function (or hand-written :class:`Kernel`) is
    compiled into its own object file, all at once (one compiler process each: the C
    compiler's time grows faster than linearly with a function's size, so pieces compile
    faster than the whole, and in parallel; long SX bodies are compiled in chunks, each its
    own file), then linked; objects and library are cached on disk under hashes of their
    sources and flags."""
    plan = library_plan(functions, fast_math)
    plan.build()
    return plan.load()


def evaluator(interpreted: Callable[[], ca.Function], jit, plan: Callable[[], Plan],
              fast_math: bool = False) -> Evaluator:
    """The Evaluator of a map whose interpreted Function ``interpreted()`` builds and whose
    compiled form ``plan()`` plans: interpreted (``jit`` false), compiled before its first call
    (true), or interpreted until hot and then compiled in the background (:data:`BACKGROUND`;
    with ``fast_math`` compiled at once: its results differ from the interpreted ones)."""
    if jit == BACKGROUND and not fast_math:
        return Evaluator(interpreted(), compiled=plan)
    if jit:
        made = plan()
        made.build()
        return Evaluator(made.load())
    return Evaluator(interpreted())


def _source(f: ca.Function | Kernel) -> tuple[ca.Function | Kernel, str]:
    """f under a C identifier, and its generated C source (a :class:`Kernel`'s own)."""
    if isinstance(f, Kernel):
        return f, f.source()
    name = re.sub(r"\W", "_", f.name())
    if name != f.name():
        f = ca.Function(name, f.mx_in(), f.call(f.mx_in()), f.name_in(), f.name_out())
    cg = ca.CodeGenerator(f"{name}.c", {"with_header": False})
    cg.add(f)
    return f, cg.dump()


_READ = re.compile(r"arg\[(\d+)\]\? arg\[\1\]\[(\d+)\] : 0")
_BODY = re.compile(r"(static int casadi_f\d+\(const casadi_real\*\* arg, casadi_real\*\* res, "
                   r"casadi_int\* iw, casadi_real\* w, int mem\) \{\n)(.*?\n)(\}\n)", re.S)


def _unchecked(code: str) -> str:
    """CasADi's C for an SX Function tests an input's pointer at every read
    (``arg[i]? arg[i][k] : 0``); on a backward step's hundreds of reads those branches nearly
    double gcc's time (its partial-redundancy elimination). Here each body tests each input
    pointer once (a null input reads zeros): the same results. Applied by
    :func:`compile_library` (the backward pass's pieces, where ``gains_step`` compiles in half
    the time and runs as fast; testing the output pointers once as well compiles no faster and
    runs 4 % slower; and :func:`~.lq.riccati.riccati_recursion`, whose cost and gain with chunks
    its docstring gives), not by :func:`compile_function`."""
    def body(match: re.Match) -> str:
        text = match.group(2)
        reads = _READ.findall(text)
        if len(reads) < 64:
            return match.group(0)
        n_in = 1 + max(int(i) for i, _ in reads)
        size = 1 + max(int(k) for _, k in reads)
        head = (f"  static const casadi_real zeros_[{size}];\n  const casadi_real* in_[{n_in}];\n"
                f"  int k_;\n  for (k_=0; k_<{n_in}; ++k_) in_[k_] = arg[k_] ? arg[k_] : zeros_;\n")
        return match.group(1) + head + _READ.sub(r"in_[\1][\2]", text) + match.group(3)
    return _BODY.sub(body, code)


#: CasADi's matrix products in generated C (``casadi_mtimes_dense``, ``casadi_mtimes``), as loops
#: over contiguous columns, the dense one over blocks of 8 × 4 entries of z kept in vector
#: registers: every entry accumulates the same products in the same order (ascending k from its
#: value before), only independent entries run side by side, so the results are the originals'
#: bit for bit, and the loops vectorise (:func:`_vector_products`).
_PRODUCTS = {
    "void casadi_mtimes_dense(": """typedef casadi_real casadi_v4 __attribute__((vector_size(32), aligned(8)));
void casadi_mtimes_dense(const casadi_real* x, casadi_int nrow_x, casadi_int ncol_x,
    const casadi_real* y, casadi_int ncol_y, casadi_real* z, casadi_int tr) {
  casadi_int i, j, k, c;
  if (tr) {
    for (i=0; i<ncol_y; ++i) {
      for (j=0; j<ncol_x; ++j) {
        for (k=0; k<nrow_x; ++k) {
          z[j + i*ncol_x] += x[k + j*nrow_x] * y[k + i*nrow_x];
        }
      }
    }
    return;
  }
  /* z += x y, each z_ji summed over k in ascending order: 8 rows x 4 columns of z at a time in
     registers, then the remaining rows and columns one by one */
  for (i=0; i + 4 <= ncol_y; i += 4) {
    const casadi_real *y0 = y + i*ncol_x, *y1 = y0 + ncol_x, *y2 = y1 + ncol_x, *y3 = y2 + ncol_x;
    casadi_real *z0 = z + i*nrow_x, *z1 = z0 + nrow_x, *z2 = z1 + nrow_x, *z3 = z2 + nrow_x;
    for (j=0; j + 8 <= nrow_x; j += 8) {
      casadi_v4 a0 = *(casadi_v4*)(z0 + j), b0 = *(casadi_v4*)(z0 + j + 4);
      casadi_v4 a1 = *(casadi_v4*)(z1 + j), b1 = *(casadi_v4*)(z1 + j + 4);
      casadi_v4 a2 = *(casadi_v4*)(z2 + j), b2 = *(casadi_v4*)(z2 + j + 4);
      casadi_v4 a3 = *(casadi_v4*)(z3 + j), b3 = *(casadi_v4*)(z3 + j + 4);
      for (k=0; k<ncol_x; ++k) {
        casadi_v4 u = *(const casadi_v4*)(x + j + k*nrow_x);
        casadi_v4 v = *(const casadi_v4*)(x + j + 4 + k*nrow_x);
        a0 += u * y0[k]; b0 += v * y0[k]; a1 += u * y1[k]; b1 += v * y1[k];
        a2 += u * y2[k]; b2 += v * y2[k]; a3 += u * y3[k]; b3 += v * y3[k];
      }
      *(casadi_v4*)(z0 + j) = a0; *(casadi_v4*)(z0 + j + 4) = b0;
      *(casadi_v4*)(z1 + j) = a1; *(casadi_v4*)(z1 + j + 4) = b1;
      *(casadi_v4*)(z2 + j) = a2; *(casadi_v4*)(z2 + j + 4) = b2;
      *(casadi_v4*)(z3 + j) = a3; *(casadi_v4*)(z3 + j + 4) = b3;
    }
    for (; j<nrow_x; ++j) {
      for (c=0; c<4; ++c) {
        casadi_real t = z[j + (i + c)*nrow_x];
        for (k=0; k<ncol_x; ++k) t += x[j + k*nrow_x] * y[k + (i + c)*ncol_x];
        z[j + (i + c)*nrow_x] = t;
      }
    }
  }
  for (; i<ncol_y; ++i) {
    casadi_real* zi = z + i*nrow_x;
    for (k=0; k<ncol_x; ++k) {
      const casadi_real* xk = x + k*nrow_x;
      casadi_real yk = y[k + i*ncol_x];
      for (j=0; j<nrow_x; ++j) zi[j] += xk[j] * yk;
    }
  }
}
""",
    "void casadi_mtimes(": """void casadi_mtimes(const casadi_real* x, const casadi_int* sp_x, const casadi_real* y, const casadi_int* sp_y, casadi_real* z, const casadi_int* sp_z, casadi_real* w, casadi_int tr) {
  casadi_int nrow_x, ncol_x, ncol_y, ncol_z, cc;
  const casadi_int *colind_x, *row_x, *colind_y, *row_y, *colind_z, *row_z;
  nrow_x = sp_x[0]; ncol_x = sp_x[1];
  colind_x = sp_x+2; row_x = sp_x + 2 + ncol_x+1;
  ncol_y = sp_y[1];
  colind_y = sp_y+2; row_y = sp_y + 2 + ncol_y+1;
  ncol_z = sp_z[1];
  colind_z = sp_z+2; row_z = sp_z + 2 + ncol_z+1;
  if (tr) {
    for (cc=0; cc<ncol_z; ++cc) {
      casadi_int kk;
      for (kk=colind_y[cc]; kk<colind_y[cc+1]; ++kk) {
        w[row_y[kk]] = y[kk];
      }
      for (kk=colind_z[cc]; kk<colind_z[cc+1]; ++kk) {
        casadi_int kk1;
        casadi_int rr = row_z[kk];
        for (kk1=colind_x[rr]; kk1<colind_x[rr+1]; ++kk1) {
          z[kk] += x[kk1] * w[row_x[kk1]];
        }
      }
    }
  } else {
    for (cc=0; cc<ncol_y; ++cc) {
      casadi_int kk;
      for (kk=colind_z[cc]; kk<colind_z[cc+1]; ++kk) {
        w[row_z[kk]] = z[kk];
      }
      for (kk=colind_y[cc]; kk<colind_y[cc+1]; ++kk) {
        casadi_int kk1, i, start = colind_x[row_y[kk]], stop = colind_x[row_y[kk]+1];
        casadi_real yk = y[kk];
        if (stop - start == nrow_x) {          /* a dense column of x: contiguous */
          const casadi_real* xc = x + start;
          for (i=0; i<nrow_x; ++i) w[i] += xc[i] * yk;
        } else {
          for (kk1=start; kk1<stop; ++kk1) w[row_x[kk1]] += x[kk1] * yk;
        }
      }
      for (kk=colind_z[cc]; kk<colind_z[cc+1]; ++kk) {
        z[kk] = w[row_z[kk]];
      }
    }
  }
}
""",
}


def _vector_products(code: str) -> tuple[str, bool]:
    """``code`` with CasADi's product helpers replaced by :data:`_PRODUCTS`, and whether it
    has any (such a unit compiles at -O3, whose vectoriser takes the loops; the rest of an MX
    Function's file is small, the SX bodies of its callees being chunks of their own)."""
    found = False
    for head, body in _PRODUCTS.items():
        start = code.find(head)
        if start >= 0:
            end = code.index("\n}\n", start) + 3
            code, found = code[:start] + body + code[end:], True
    return code, found or "casadi_mtimes_dense_sparse(" in code


#: An SX Function's body longer than twice this many statements is compiled as several C
#: functions of this many statements, each in its own file: gcc's time per function grows
#: faster than linearly with its length, and the files compile in parallel (N = 5 unicycle
#: game: 11 → 8 s of compiler CPU for the backward pass, the same run time; the three-player
#: game's pieces stay whole).
CHUNK_STATEMENTS = 4000
#: In the file of an MX Function with matrix products (compiled at -O3, :func:`_vector_products`)
#: the SX bodies longer than this are compiled in files of their own, at -O2.
SEPARATE_STATEMENTS = 200

_VAR = re.compile(r"\ba(\d+)\b")
_ASSIGN = re.compile(r"^  a(\d+)=")
_DECLARE = re.compile(r"^  casadi_real a\d+(, a\d+)*;$")
_CHUNK_ARGS = ("(const casadi_real** arg, const casadi_real** in_, casadi_real** res, "
               "casadi_real* restrict v_)")
_BODY_ID = re.compile(r"static int casadi_(f\d+)\(const casadi_real\*\* arg, casadi_real\*\* res, "
                      r"casadi_int\* iw, casadi_real\* w, int mem\) \{\n(.*?\n)\}\n", re.S)


def _chunked(name: str, code: str, longer: int | None = None
             ) -> tuple[str, list[tuple[str, str]]]:
    """``code`` with each SX body of more than ``longer`` (default 2 × :data:`CHUNK_STATEMENTS`)
    statements cut into chunks of at most :data:`CHUNK_STATEMENTS` statements, and the chunks'
    sources ``(C name, source)``. A chunk reads the variables it needs from earlier chunks from
    an array and stores those later chunks need: the same statements, so the same results."""
    longer = 2 * CHUNK_STATEMENTS if longer is None else longer
    preamble = code[:code.index("/* Configuration this file was compiled with */")]
    prefix = f"#define CASADI_PREFIX(ID) {name}_ ## ID"
    chunks = []
    if prefix not in preamble:            # helpers could not be renamed per chunk file
        return code, chunks

    def body(match: re.Match) -> str:
        lines = match.group(2).split("\n")[:-1]
        head, statements, tail = [], [], []
        for line in lines:
            if _DECLARE.match(line):
                continue
            if _ASSIGN.match(line) or line.startswith("  if (res["):
                statements.append(line)
            else:
                (tail if statements else head).append(line)
        if len(statements) <= longer or tail != ["  return 0;"]:
            return match.group(0)
        parts = [statements[i:i + CHUNK_STATEMENTS]
                 for i in range(0, len(statements), CHUNK_STATEMENTS)]
        written, needed = [], []          # per chunk: variables assigned; read before assigned
        for part in parts:
            assigned, live_in = set(), set()
            for line in part:
                lhs = _ASSIGN.match(line)
                live_in.update(v for v in _VAR.findall(line[lhs.end():] if lhs else line)
                               if v not in assigned)
                if lhs:
                    assigned.add(lhs.group(1))
            written.append(assigned), needed.append(live_in)
        inputs = "in_" if "in_[" in match.group(2) else "arg"
        calls = []
        for c, part in enumerate(parts):
            live_out = set()
            for v in written[c]:
                for d in range(c + 1, len(parts)):
                    if v in needed[d]:
                        live_out.add(v)
                    if v in needed[d] or v in written[d]:
                        break
            used = sorted({v for line in part for v in _VAR.findall(line)}, key=int)
            fn = f"{name}_{match.group(1)}_{c}"
            source = (preamble.replace(prefix, f"#define CASADI_PREFIX(ID) {fn}_ ## ID")
                      + f"void {fn}{_CHUNK_ARGS} {{\n"
                      + f"  casadi_real {', '.join('a' + v for v in used)};\n"
                      + "".join(f"  a{v}=v_[{int(v)}];\n" for v in sorted(needed[c], key=int))
                      + "".join(line + "\n" for line in part)
                      + "".join(f"  v_[{int(v)}]=a{v};\n" for v in sorted(live_out, key=int))
                      + "}\n")
            chunks.append((fn, source))
            calls.append((fn, f"  {fn}(arg, {inputs}, res, v_);\n"))
        size = 1 + max(int(v) for line in statements for v in _VAR.findall(line))
        header = match.group(0)[:match.start(2) - match.start(0)]
        return ("".join(f"void {fn}{_CHUNK_ARGS};\n" for fn, _ in calls) + header
                + "".join(line + "\n" for line in head) + f"  casadi_real v_[{size}];\n"
                + "".join(call for _, call in calls) + "  return 0;\n}\n")
    return _BODY_ID.sub(body, code), chunks


def _flags(fast_math: bool) -> tuple[str, ...]:
    return FAST_FLAGS if fast_math else FLAGS


def _kernel_flags(flags: tuple[str, ...]) -> tuple[str, ...]:
    """A :class:`Kernel`'s flags: -O3, which makes the ``propagate`` kernel's
    vector loops 2× faster than -O2 (the same lane-wise arithmetic)."""
    return tuple("-O3" if f == "-O2" else f for f in flags)


def _key(source: str, flags, *extra: str) -> str:
    """A hash of everything the compiled file depends on."""
    text = "\0".join([source, compiler(), *flags, *extra, ca.__version__, _host()])
    return hashlib.sha256(text.encode()).hexdigest()[:20]


def _host() -> str:
    """What -march=native compiles for: the machine and CPU model (so a shared cache is safe)."""
    try:
        cpu = next((line for line in Path("/proc/cpuinfo").read_text().splitlines()
                    if line.startswith("model name")), "")
    except OSError:
        cpu = ""
    return f"{platform.machine()} {cpu}"


#: A map compiled in the background (:data:`BACKGROUND`) first looks for its library in the disk
#: cache once it has spent this long in the virtual machine (so maps called rarely never
#: generate C), and loads it at once if found.
CHECK_SECONDS = 0.02
#: ... and, if not found, compiles it (in the background) once its time in the virtual machine
#: reaches this share of the compiler CPU the library needs (:meth:`Plan.compile_seconds`): the
#: compiler's work is spent on the maps a run uses enough to gain from it, and the library
#: serves later runs too (so less than the break-even share of 1).
COMPILE_SHARE = 0.25
_log = logging.getLogger("intentdemo.compiled")
_tier_seconds = [0.0]


def tier_seconds() -> float:
    """Time this process has spent generating and loading the compiled forms of maps compiled in
    the background (the compiling itself runs beside it)."""
    return _tier_seconds[0]


class _Tier:
    """The state of a map on its way from the virtual machine to compiled code."""

    def __init__(self, plan: Callable[[], Plan]):
        self.make, self.plan, self.pending = plan, None, None
        self.seconds, self.next = 0.0, CHECK_SECONDS


class Evaluator:
    """``f`` evaluated on numpy arrays in place (inputs read, outputs written, no conversion).

    With ``compiled`` (a callable planning its compiled form, :func:`evaluator`), ``f`` is the
    interpreted Function of a map compiled in the background: its calls are timed, and once
    hot (:data:`CHECK_SECONDS`, :data:`COMPILE_SHARE`) the library is loaded from the disk cache
    or compiled on the background thread; the calls after it is ready (bound calls too) run the
    compiled code, whose results are the interpreted ones bit for bit."""

    def __init__(self, f: ca.Function, compiled: Callable[[], Plan] | None = None):
        self.function = f
        self._buffer, self._eval = f.buffer()
        self._lock = threading.RLock()
        self._n_in = [f.nnz_in(i) for i in range(f.n_in())]
        self._n_out = [f.nnz_out(i) for i in range(f.n_out())]
        for i in range(f.n_out()):
            if not f.sparsity_out(i).is_dense():
                raise ValueError(f"{f.name()}: output {f.name_out(i)} is not dense (densify it)")
        self._tier = None if compiled is None else _Tier(compiled)

    @property
    def compiling(self) -> bool:
        """Whether the map still runs interpreted on its way to compiled code."""
        return self._tier is not None

    def __call__(self, inputs, outputs) -> None:
        with self._lock:      # one buffer: threads sharing the evaluator (shared maps) take turns
            self._set(self._buffer, inputs, outputs)
            if self._tier is None:
                self._eval()
            else:
                t0 = time.perf_counter()
                self._eval()
                self._interpreted(time.perf_counter() - t0)

    def bind(self, inputs, outputs) -> Callable[[], None]:
        """A call of f on these arrays, checked and bound once: each call of the returned
        function only evaluates (reading the inputs' and writing the outputs' current memory,
        so update them in place, never rebind the names)."""
        inputs, outputs = tuple(inputs), tuple(outputs)
        bound = []                # [the Function bound, its buffer, its evaluation]

        def rebind():
            f = self.function
            buffer, evaluate = f.buffer()
            self._set(buffer, inputs, outputs)
            bound[:] = [f, buffer, evaluate]
        rebind()
        if self._tier is None:
            evaluate = bound[2]

            def call() -> None:
                evaluate()
        else:
            def call() -> None:
                if bound[0] is not self.function:      # compiled since the last call
                    rebind()
                if self._tier is None:
                    bound[2]()
                    return
                t0 = time.perf_counter()
                bound[2]()
                self._interpreted(time.perf_counter() - t0)
        call.arrays = (bound, inputs, outputs)  # kept alive with the call
        return call

    def wait_compiled(self, timeout: float | None = None) -> bool:
        """Wait for a background compile this map started (tests; a run never waits) and switch
        to it; whether the map now runs compiled code."""
        tier = self._tier
        if tier is not None and tier.pending is not None:
            try:
                tier.pending.result(timeout)
            except Exception:  # noqa: BLE001 — reported by _advance
                pass
            with self._lock:
                self._advance()
        return self._tier is None and self.function.is_a("External")

    def _interpreted(self, seconds: float) -> None:
        tier = self._tier
        tier.seconds += seconds
        if tier.seconds >= tier.next or tier.pending is not None and tier.pending.done():
            with self._lock:
                self._advance()

    def _advance(self) -> None:
        """The next step on the way to compiled code (see the class docstring)."""
        tier = self._tier
        if tier is None:
            return
        t0 = time.perf_counter()
        try:
            if tier.pending is not None:
                if tier.pending.done():
                    try:
                        tier.pending.result()
                    except Exception as exc:  # noqa: BLE001 — the interpreted map goes on
                        _log.warning("%s stays interpreted: %s", self.function.name(), exc)
                        self._tier = None
                        return
                    self._adopt(tier.plan)
                return
            if tier.plan is None:
                tier.plan = tier.make()
                if tier.plan.ready():
                    self._adopt(tier.plan)
                    return
                if not compiler_available():
                    self._tier = None
                    return
                tier.next = max(tier.next, COMPILE_SHARE * tier.plan.compile_seconds())
            if tier.seconds >= tier.next:
                tier.pending = in_background(str(tier.plan.library), tier.plan.build)
                tier.next = float("inf")
        finally:
            _tier_seconds[0] += time.perf_counter() - t0

    def _adopt(self, plan: Plan) -> None:
        """Run the compiled library from now on (bound calls rebind at their next call)."""
        f = plan.load()
        self._buffer, self._eval = f.buffer()
        self.function, self._tier = f, None

    def _set(self, buffer, inputs, outputs) -> None:
        if len(inputs) != len(self._n_in) or len(outputs) != len(self._n_out):
            raise ValueError(f"{self.function.name()}: needs {len(self._n_in)} inputs and "
                             f"{len(self._n_out)} outputs, got {len(inputs)} and {len(outputs)}")
        for i, a in enumerate(inputs):
            buffer.set_arg(i, memoryview(self._check(a, self._n_in[i], "input", i)))
        for i, a in enumerate(outputs):
            buffer.set_res(i, memoryview(self._check(a, self._n_out[i], "output", i)))

    def _check(self, a: np.ndarray, size: int, what: str, i: int) -> np.ndarray:
        if a.dtype != np.float64 or not a.flags.c_contiguous or a.size != size:
            raise ValueError(f"{self.function.name()}: {what} {i} must be a C-contiguous float64 "
                             f"array of {size} numbers, got {a.dtype} {a.shape}")
        return a


def contiguous(a) -> np.ndarray:
    """``a`` as a C-contiguous float64 array (no copy when it already is one)."""
    return np.ascontiguousarray(a, dtype=np.float64)
