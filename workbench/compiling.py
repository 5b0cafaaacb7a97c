"""Compiled integrands: NGSolve's C++ code generation for the residual and its Jacobian.

``CoefficientFunction.Compile()`` flattens an expression tree into a list of
steps that is still interpreted; ``Compile(realcompile=True)`` writes that list
as C++, compiles it with ``ngscxx`` and loads it.  Measured on the Turek-Hron
FSI3 problem (k = 2, 23 397 unknowns, one core): one residual evaluation
0.099 s -> 0.011 s, one Jacobian assembly 1.38 s -> 0.22 s, for about 45 s of
compilation when the problem is built: it pays for long runs and costs
short ones (tests, coarse presets) their run time.

The saving is about 2e-5 s per unknown and Newton iteration (a residual, a
solve's share of Jacobian refreshes), so the compilation is repaid after
some 2e6 unknown-iterations; :func:`wanted` compiles from :data:`MIN_WORK`
(a margin above that: compilation times vary with the machine's load).
``FSI_WORKBENCH_COMPILE`` overrides the decision: ``on`` (always, if a
compiler works), ``off`` (never), ``auto`` (the default).

NGSolve's ``ngscxx`` compiles through ``/usr/bin/ccache`` where it exists, and
the generated code keeps the addresses it needs in a file of their own, so a
later run of the same scene and mesh reuses the compiled objects
(:func:`cache`; measurements in docs/performance.md).

``ngscxx`` and ``ngsld`` are shell scripts that start Python twice per call to
ask for NGSolve's include and link flags (``import ngsolve.config``, about
0.6 s each): with the compiled objects cached, these start-ups were most of a
compilation.  :func:`fast_scripts` writes copies of both scripts with those
answers filled in (computed once, in this process, by the same calls) and puts
them first on the ``PATH`` NGSolve's code generation searches: the same
compiler command lines, without the start-ups.

The generated code names the addresses it holds ``compiled_code_pointer<N>``
with a counter that runs on over every compilation in a process, so the
code of an integrand compiled a second time in one process (a remeshed
problem's) differed from the first in its names alone and missed the cache
every time.  The filled-in ``ngscxx`` first renumbers the names in each file
it compiles from 0 (:data:`_RENUMBER`) and gives them hidden visibility, so
that each library binds its own and no two libraries' names can meet: the
same code, cached, whatever was compiled before it.
"""

from __future__ import annotations

import atexit
import functools
import os
import re
import shlex
import shutil
import sys
import tempfile
from time import perf_counter

#: Unknowns times Newton iterations from which a run compiles its integrands under ``auto``.
MIN_WORK = 5e6


def _put_interpreter_on_path() -> None:
    """``ngscxx`` asks ``python3`` on the PATH for NGSolve's include paths: make that
    the interpreter running NGSolve (a virtual environment's ``bin`` need not be on it)."""
    here = os.path.dirname(sys.executable)
    path = os.environ.get("PATH", "")
    if here not in path.split(os.pathsep):
        os.environ["PATH"] = here + os.pathsep + path


#: The Python one-liners of NGSolve's ``ngscxx`` / ``ngsld`` scripts this module answers
#: in-process (each script's ``$(python3 -c "...")``), and how.
_ANSWERS = {
    "import sysconfig;print(sysconfig.get_path('include'))":
        lambda: __import__("sysconfig").get_path("include"),
    "import ngsolve.config as c; print(c.get_compile_include_args())":
        lambda: __import__("ngsolve.config", fromlist=["c"]).get_compile_include_args(),
    "import ngsolve.config as c; print(c.get_link_lib_args())":
        lambda: __import__("ngsolve.config", fromlist=["c"]).get_link_lib_args(),
}
_PYTHON_CALL = re.compile(r"""\$\(python3 -c ?"([^"]*)"\)""")
#: Perl program the filled-in ``ngscxx`` runs on each source file before compiling it:
#: the address names renumbered from the file's smallest, declared hidden.
_RENUMBER = r"""
local $/; my $code = <>; my @n = $code =~ /compiled_code_pointer(\d+)/g;
if (@n) {
    my $base = (sort { $a <=> $b } @n)[0];
    $code =~ s/compiled_code_pointer(\d+)/"compiled_code_pointer" . ($1 - $base)/ge;
    my $hidden = '__attribute__((visibility("hidden")))';
    $code =~ s/(\s)void \* compiled_code_pointer/$1$hidden void * compiled_code_pointer/g;
}
print $code;
"""
#: Shell lines put at the top of the filled-in ``ngscxx`` (after its first line).
_RENUMBER_CALL = """for source in "$@"; do
  case "$source" in
    *.cpp) if [ -f "$source" ] && command -v perl >/dev/null; then
             perl {renumber} "$source" > "$source.renumbered" \\
               && mv "$source.renumbered" "$source"
           fi;;
  esac
done
"""


def _filled_in(script: str, origin: str) -> str | None:
    """``script`` (the text of ``ngscxx`` or ``ngsld`` from directory ``origin``) with
    its Python calls replaced by their answers; None where one is not known."""
    def answer(match):
        known = _ANSWERS.get(match.group(1).strip())
        if known is None:
            raise KeyError(match.group(1))
        return shlex.quote(str(known()).strip())

    try:
        text = _PYTHON_CALL.sub(answer, script)
    except (KeyError, ImportError, AttributeError):
        return None
    if "python3 -c" in text:
        return None
    return text.replace("$(dirname $0)", shlex.quote(origin))


@functools.cache
def fast_scripts() -> str | None:
    """The directory of the filled-in ``ngscxx`` and ``ngsld`` (see the module's
    docstring), put first on ``PATH``; None (and ``PATH`` unchanged) where a script
    is missing or asks Python something not in :data:`_ANSWERS`."""
    _put_interpreter_on_path()
    texts = {}
    for name in ("ngscxx", "ngsld"):
        path = shutil.which(name)
        try:
            with open(path or "", encoding="utf-8") as f:
                text = _filled_in(f.read(), os.path.dirname(os.path.realpath(path)))
        except (OSError, UnicodeDecodeError):
            return None
        if text is None:
            return None
        texts[name] = text
    where = tempfile.mkdtemp(prefix="fsi_workbench_ngscxx_")
    atexit.register(shutil.rmtree, where, True)
    renumber = os.path.join(where, "renumber.pl")
    first, _, rest = texts["ngscxx"].partition("\n")
    texts["ngscxx"] = (first + "\n" + _RENUMBER_CALL.replace("{renumber}", shlex.quote(renumber))
                       + rest)
    texts["renumber.pl"] = _RENUMBER
    for name, text in texts.items():
        target = os.path.join(where, name)
        with open(target, "w", encoding="utf-8") as f:
            f.write(text)
        os.chmod(target, 0o755)
    os.environ["PATH"] = where + os.pathsep + os.environ.get("PATH", "")
    return where


@functools.cache
def available() -> bool:
    """Whether C++ code generation works here (one tiny expression compiled, once)."""
    fast_scripts()  # puts the interpreter on PATH too, whether or not it fills the scripts in
    try:
        from ngsolve import CoefficientFunction

        (CoefficientFunction(1.0) * 2.0).Compile(realcompile=True, wait=True)
        return True
    except Exception:  # noqa: BLE001 - no compiler, no headers: fall back to interpretation
        return False


#: Seconds this process spent compiling integrands to C++ (:func:`compile_cf`).
seconds = 0.0


@functools.cache
def cache() -> str | None:
    """The compiler cache ``ngscxx`` goes through here: ``"ccache"`` where the script
    calls ``/usr/bin/ccache`` and that exists, else None (every run compiles afresh)."""
    _put_interpreter_on_path()
    script = shutil.which("ngscxx")
    try:
        with open(script or "", encoding="utf-8", errors="replace") as f:
            calls = "/usr/bin/ccache" in f.read()
    except OSError:
        return None
    return "ccache" if calls and os.path.exists("/usr/bin/ccache") else None


def report(real: bool, since: float = 0.0) -> dict:
    """What the run's metadata says about compiling: whether it compiled, the seconds
    of compiling in this process since :data:`seconds` read ``since``, the cache."""
    return {"compiled": bool(real), "compile_time_s": seconds - since,
            "compile_cache": cache()}


def wanted(work: float) -> bool:
    """Whether a run of ``work`` unknowns times Newton iterations should compile."""
    mode = os.environ.get("FSI_WORKBENCH_COMPILE", "auto").lower()
    if mode == "off" or (mode == "auto" and work < MIN_WORK):
        return False
    return available()


def compile_cf(cf, real: bool, maxderiv: int = 2):
    """``cf`` compiled: to C++ when ``real`` (see :func:`available`), else interpreted.

    ``maxderiv`` is the order of the derivatives the generated code carries:
    1 for a residual that is also linearised, 0 for one that is only evaluated.
    """
    global seconds
    if real:
        fast_scripts()
        t0 = perf_counter()
        compiled = cf.Compile(realcompile=True, maxderiv=maxderiv, wait=True)
        seconds += perf_counter() - t0
        return compiled
    return cf.Compile()
