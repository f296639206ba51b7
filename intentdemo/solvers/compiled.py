"""Calling CasADi Functions on numpy arrays in place, optionally as C code compiled once.

* :class:`Evaluator` binds a Function's inputs and outputs to numpy memory (``Function.buffer``):
  no numpy ↔ DM conversion (≈50 ns per number), about 2 µs of Python per argument. The arrays
  must be float64, C-contiguous and of the Function's (dense) sizes: a numpy array (T, a, b) in
  C order is the CasADi matrix b × (T·a) whose t-th block is the transpose of the numpy slice [t].
* :func:`compile_function` generates C for a Function, compiles it with the C compiler
  (``$CC``, default gcc) into a shared library cached on disk under
  ``$INTENTDEMO_CACHE`` (default ``~/.cache/intentdemo``), keyed by a hash of the source and
  flags, and loads it as an external Function: a second run does not recompile.

Compilation is optional (``jit=True`` in the solvers, or ``INTENTDEMO_JIT=1`` in the environment
for every problem that does not say); the default path needs no compiler and evaluates the same
Functions in CasADi's virtual machine.
"""

from __future__ import annotations

import hashlib
import os
import platform
import re
import shutil
import subprocess
import tempfile
import threading
from pathlib import Path
from typing import Callable, NamedTuple, Sequence

import casadi as ca
import numpy as np

from ..io.errors import SolverError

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


def jit_default() -> bool:
    """Whether problems compile by default: ``$INTENTDEMO_JIT`` set to anything but '' or '0'."""
    return os.environ.get("INTENTDEMO_JIT", "0") not in ("", "0")


def cache_dir() -> Path:
    return Path(os.environ.get("INTENTDEMO_CACHE", Path.home() / ".cache" / "intentdemo"))


def compile_function(f: ca.Function, fast_math: bool = False) -> ca.Function:
    """``f`` as compiled C code (a CasADi external), built once and cached on disk."""
    f, source = _source(f)
    flags = _flags(fast_math)
    so = cache_dir() / f"{f.name()}_{_key(source, flags)}.so"
    if not so.is_file():
        _run_compiler([(f.name(), source, so, [*flags, "-shared", "-Wl,-Bsymbolic"], [])])
    return ca.external(f.name(), str(so))


def compile_library(functions: Sequence[ca.Function | Kernel], fast_math: bool = False
                    ) -> ca.Function:
    """The last of ``functions`` as compiled C code (a CasADi external) in one library with
    the others, which it calls. Each Function (or hand-written :class:`Kernel`) is
    compiled into its own object file, all at once (one compiler process each: the C
    compiler's time grows faster than linearly with a function's size, so pieces compile
    faster than the whole, and in parallel; long SX bodies are compiled in chunks, each its
    own file), then linked; objects and library are cached on disk under hashes of their
    sources and flags."""
    flags = (*_flags(fast_math), *PIECE_FLAGS)
    jobs, objects = [], []
    for f in functions:
        f, source = _source(f)
        name = c_name(f)
        own, units = flags, [(name, source)]
        if isinstance(f, Kernel):
            own = _kernel_flags(flags)
        else:
            source, chunks = _chunked(name, _unchecked(source))
            units = [(name, source), *chunks]
        for unit, text in units:
            obj = cache_dir() / f"{unit}_{_key(text, own)}.o"
            if not obj.is_file():
                jobs.append((unit, text, obj, [*own, "-c"], []))
            objects.append(obj)
    so = cache_dir() / f"{name}_{_key('', flags, *(obj.name for obj in objects))}.so"
    if not so.is_file():
        _run_compiler(jobs)
        _run_compiler([(name, None, so, [*flags, "-shared", "-Wl,-Bsymbolic"],
                        [str(obj) for obj in objects])])
    return ca.external(name, str(so))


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


#: An SX Function's body longer than twice this many statements is compiled as several C
#: functions of this many statements, each in its own file: gcc's time per function grows
#: faster than linearly with its length, and the files compile in parallel (N = 5 unicycle
#: game: 11 → 8 s of compiler CPU for the backward pass, the same run time; the three-player
#: game's pieces stay whole).
CHUNK_STATEMENTS = 4000

_VAR = re.compile(r"\ba(\d+)\b")
_ASSIGN = re.compile(r"^  a(\d+)=")
_DECLARE = re.compile(r"^  casadi_real a\d+(, a\d+)*;$")
_CHUNK_ARGS = ("(const casadi_real** arg, const casadi_real** in_, casadi_real** res, "
               "casadi_real* restrict v_)")
_BODY_ID = re.compile(r"static int casadi_(f\d+)\(const casadi_real\*\* arg, casadi_real\*\* res, "
                      r"casadi_int\* iw, casadi_real\* w, int mem\) \{\n(.*?\n)\}\n", re.S)


def _chunked(name: str, code: str) -> tuple[str, list[tuple[str, str]]]:
    """``code`` with each long SX body cut into chunks of :data:`CHUNK_STATEMENTS` statements
    and the chunks' sources ``(C name, source)``. A chunk reads the variables it needs from
    earlier chunks from an array and stores those later chunks need: the same statements, so
    the same results."""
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
        if len(statements) <= 2 * CHUNK_STATEMENTS or tail != ["  return 0;"]:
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
    text = "\0".join([source, _compiler(), *flags, *extra, ca.__version__, _host()])
    return hashlib.sha256(text.encode()).hexdigest()[:20]


def _compiler() -> str:
    return os.environ.get("CC", "gcc")


def compiler_available() -> bool:
    """Whether the C compiler (``$CC``, default gcc) is on PATH."""
    return shutil.which(_compiler()) is not None


def _run_compiler(jobs) -> None:
    """Run the jobs (name, C source or None, target, flags, extra inputs) in parallel; each
    target appears atomically (a concurrent run sees the old file or the new one)."""
    if not jobs:
        return
    cc = _compiler()
    if shutil.which(cc) is None:
        raise SolverError(f"jit=True needs a C compiler: '{cc}' is not on PATH (set $CC, or "
                          "use the default jit=False, which needs none)")
    cache_dir().mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(dir=cache_dir()) as tmp:
        running = []
        for name, source, target, flags, extra in jobs:
            inputs = list(extra)
            if source is not None:
                inputs.insert(0, str(Path(tmp) / f"{name}.c"))
                Path(inputs[0]).write_text(source)
            out = Path(tmp) / target.name
            running.append((name, target, out, subprocess.Popen(
                [cc, *flags, *inputs, "-o", str(out), "-lm"], stdout=subprocess.PIPE,
                stderr=subprocess.PIPE, text=True)))
        for name, target, out, proc in running:
            _, err = proc.communicate()
            if proc.returncode != 0:
                raise SolverError(f"compiling {name} with {cc} failed:\n{err[-2000:]}")
            os.replace(out, target)


def _host() -> str:
    """What -march=native compiles for: the machine and CPU model (so a shared cache is safe)."""
    try:
        cpu = next((line for line in Path("/proc/cpuinfo").read_text().splitlines()
                    if line.startswith("model name")), "")
    except OSError:
        cpu = ""
    return f"{platform.machine()} {cpu}"


class Evaluator:
    """``f`` evaluated on numpy arrays in place (inputs read, outputs written, no conversion)."""

    def __init__(self, f: ca.Function):
        self.function = f
        self._buffer, self._eval = f.buffer()
        self._lock = threading.Lock()
        self._n_in = [f.nnz_in(i) for i in range(f.n_in())]
        self._n_out = [f.nnz_out(i) for i in range(f.n_out())]
        for i in range(f.n_out()):
            if not f.sparsity_out(i).is_dense():
                raise ValueError(f"{f.name()}: output {f.name_out(i)} is not dense (densify it)")

    def __call__(self, inputs, outputs) -> None:
        with self._lock:      # one buffer: threads sharing the evaluator (shared maps) take turns
            self._set(self._buffer, inputs, outputs)
            self._eval()

    def bind(self, inputs, outputs) -> Callable[[], None]:
        """A call of f on these arrays, checked and bound once: each call of the returned
        function only evaluates (reading the inputs' and writing the outputs' current memory,
        so update them in place, never rebind the names)."""
        buffer, evaluate = self.function.buffer()
        self._set(buffer, inputs, outputs)
        arrays = (buffer, tuple(inputs), tuple(outputs))  # kept alive with the call

        def call() -> None:
            evaluate()
        call.arrays = arrays
        return call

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
