"""The C toolchain: the compiler, its flags and what a compiled library's key depends on.

Compiler and flags
    ``$CC`` (it may carry arguments, e.g. ``ccache gcc``), else the first of
    cc, gcc, clang on PATH (:func:`find_compiler`).  Flags
    (:func:`compiler_flags`): ``-O2``, then ``$ACM_DESIGN_CFLAGS`` (shell-split;
    they add to the defaults, so a later ``-O3`` wins over ``-O2``), then
    ``-march=$ACM_DESIGN_MARCH`` when set, then ``-fPIC -shared``, which a
    shared library needs and which are therefore always present.  A flag that
    targets one CPU puts the CPU in the library's key (:func:`key_parts`).
"""

from __future__ import annotations

import hashlib
import os
import platform
import shlex
import shutil
from dataclasses import dataclass
from pathlib import Path

import casadi as ca

from acm_design.errors import InputError
from acm_design.simulation.build_folders import cache_dir

REQUIRED_CFLAGS = ("-fPIC", "-shared")
DEFAULT_CFLAGS = ("-O2", *REQUIRED_CFLAGS)


def split_words(text: str) -> list[str]:
    """Shell-split ``text``; plain whitespace split if its quoting is broken."""
    try:
        return shlex.split(text)
    except ValueError:
        return text.split()


def with_required(flags) -> tuple[str, ...]:
    flags = tuple(flags)
    return flags + tuple(f for f in REQUIRED_CFLAGS if f not in flags)


#: flags that make code for one CPU: a library built with them is keyed by the CPU model
CPU_SPECIFIC = ("-march", "-mcpu", "-mtune=native", "-mavx", "-mfma", "-msse", "-mbmi")


def compiler_flags() -> tuple[str, ...]:
    """Flags for the C compiler.

    Returns
    -------
    tuple of str
        ``-O2``, then ``$ACM_DESIGN_CFLAGS`` (shell-split, added to the
        defaults: a later ``-O`` wins), then ``-march=$ACM_DESIGN_MARCH`` when
        set (``native``, or a portable level such as ``x86-64-v3``), then
        ``-fPIC -shared`` unless already given.

    Raises
    ------
    InputError
        ``$ACM_DESIGN_MARCH`` is not a plain architecture name.
    """
    flags = ["-O2", *split_words(os.environ.get("ACM_DESIGN_CFLAGS", ""))]
    march = os.environ.get("ACM_DESIGN_MARCH", "").strip()
    if march:
        if not march[0].isalnum() or not all(c.isalnum() or c in "._-" for c in march):
            raise InputError(
                f"ACM_DESIGN_MARCH = {march!r}: expected an architecture such as native or "
                "x86-64-v3"
            )
        flags.append(f"-march={march}")
    return with_required(tuple(flags))


def cpu_identity() -> str:
    """The CPU for cache keys: machine, model name and a hash of its instruction-set flags.

    The flags (``/proc/cpuinfo``'s ``flags``/``Features``) are what ``-march=native``
    compiles for; a model name alone is too coarse (clouds report generic names).
    """
    model, flags = platform.processor(), ""
    try:
        with open("/proc/cpuinfo", encoding="utf-8", errors="replace") as f:
            for line in f:
                key, _, value = line.partition(":")
                key = key.strip().lower()
                if key in ("model name", "cpu model", "hardware") and model == platform.processor():
                    model = value.strip()
                elif key in ("flags", "features") and not flags:
                    flags = " ".join(sorted(value.split()))
    except OSError:
        pass
    digest = hashlib.sha256(flags.encode()).hexdigest()[:12]
    return f"{platform.machine()} {model} flags={digest}"


def key_parts(cflags) -> list[str]:
    """What beyond the source and the compiler a library depends on: the flags, CasADi, and
    the CPU model when a flag targets one CPU (a shared cache never loads it on another)."""
    parts = [*cflags, ca.__version__]
    if any(f.startswith(CPU_SPECIFIC) for f in cflags):
        parts.append("cpu=" + cpu_identity())
    return parts


def find_compiler() -> str | None:
    """The C compiler to use.

    Returns
    -------
    str or None
        ``$CC`` if set and its first word is an executable program (None if
        not), else the first of cc, gcc, clang on PATH, else None.
    """
    env = os.environ.get("CC")
    if env:
        words = split_words(env)
        return env if words and shutil.which(words[0]) else None
    for name in ("cc", "gcc", "clang"):
        if shutil.which(name):
            return name
    return None


@dataclass(frozen=True)
class Toolchain:
    """How to build: the C compiler, its flags and the cache folder, passed as one object.

    Attributes
    ----------
    compiler : str or None
        Compiler command (None: no usable compiler, run on the VM).
    cflags : tuple of str
        Flags (``-fPIC -shared`` always among them).
    cache : Path
        Cache folder of compiled libraries.
    cc_setting : str or None
        ``$CC`` as given (for the warning when it is unusable).
    """

    compiler: str | None
    cflags: tuple
    cache: Path
    cc_setting: str | None = None

    @classmethod
    def from_environment(cls) -> Toolchain:
        """``$CC`` (else cc, gcc, clang), ``$ACM_DESIGN_CFLAGS``, ``$ACM_DESIGN_CACHE``."""
        return cls(find_compiler(), compiler_flags(), cache_dir(), os.environ.get("CC"))


def toolchain_key(toolchain) -> tuple | str:
    """What of a toolchain a loaded artifact depends on (``"vm"`` without one)."""
    if toolchain is None:
        return "vm"
    return (toolchain.compiler, toolchain.cflags, str(toolchain.cache))
