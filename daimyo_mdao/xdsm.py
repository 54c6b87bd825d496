"""XDSM diagrams from an :class:`~daimyo_mdao.architecture.Architecture`, and the model check.

:func:`write_xdsm` draws the architecture with pyXDSM. It always writes the
TikZ picture (``NAME.tikz``), a standalone LaTeX document around it
(``NAME.tex``) and a copy of pyXDSM's ``diagram_styles.tex`` next to them, so the
folder compiles anywhere (pyXDSM itself points at its installed copy by
absolute path). It compiles ``NAME.pdf`` with ``pdflatex`` when that is on
``PATH`` (or when asked to). The compilation runs ``pdflatex`` inside the
output folder itself, because pyXDSM's own ``write(build=True)`` resolves the
``.tex`` against the current directory and fails for any other ``outdir``.

LaTeX needed to compile: ``pdflatex`` with TikZ/PGF, ``amsmath``, ``amssymb``,
``geometry``, ``preview`` and ``sfmath`` (on Debian/Ubuntu:
``apt-get install texlive-latex-base texlive-latex-recommended texlive-pictures
texlive-latex-extra preview-latex-style``).

:func:`check_model_matches` compares the blocks with an OpenMDAO problem's
top-level subsystems and driver, so a test can prove that the diagram and the
model describe the same thing.
"""

from __future__ import annotations

import re
import shutil
import subprocess
from dataclasses import dataclass, field
from pathlib import Path

import openmdao.api as om
from openmdao.core.driver import Driver
from pyxdsm.XDSM import XDSM

from daimyo_mdao.architecture import BLOCK_KINDS, Architecture

#: Name of the TikZ style file written next to every diagram.
STYLE_FILE = "diagram_styles.tex"


@dataclass(frozen=True)
class XDSMFiles:
    r"""Paths written by :func:`write_xdsm`.

    Attributes
    ----------
    tex : Path
        Standalone LaTeX document (compile it in its folder).
    tikz : Path
        The TikZ picture, for ``\input`` into another document.
    styles : Path
        The pyXDSM TikZ styles the picture uses.
    pdf : Path or None
        The compiled diagram, ``None`` when it was not compiled.
    """

    tex: Path
    tikz: Path
    styles: Path
    pdf: Path | None = None

    def paths(self) -> list[Path]:
        """Return every written path."""
        return [p for p in (self.tex, self.tikz, self.styles, self.pdf) if p is not None]


def to_pyxdsm(architecture: Architecture, use_sfmath: bool = True) -> XDSM:
    """Translate an architecture into a :class:`pyxdsm.XDSM.XDSM` object.

    Blocks become systems (diagonal), flows between blocks connections,
    flows from ``None`` inputs (top row), flows to ``None`` outputs (left
    column), and process chains process lines.

    Parameters
    ----------
    architecture : Architecture
        What to draw.
    use_sfmath : bool
        Typeset math in sans serif, as pyXDSM does by default.

    Returns
    -------
    XDSM
        The diagram, ready for ``write``.
    """
    x = XDSM(use_sfmath=use_sfmath)
    for block in architecture.blocks:
        x.add_system(block.name, BLOCK_KINDS[block.kind], _label(block.label),
                     stack=block.stack)
    for flow in architecture.flows:
        label = _label(flow.label)
        if flow.source is None:
            x.add_input(flow.target, label)
        elif flow.target is None:
            x.add_output(flow.source, label, side="left")
        else:
            x.connect(flow.source, flow.target, label)
    for chain in architecture.process_chains:
        x.add_process(list(chain), arrow=True)
    return x


def write_xdsm(
    architecture: Architecture,
    out_dir: str | Path,
    name: str = "xdsm",
    build: bool | None = None,
    quiet: bool = True,
) -> XDSMFiles:
    """Write the XDSM of an architecture as TikZ/LaTeX, and as PDF when LaTeX is present.

    Parameters
    ----------
    architecture : Architecture
        What to draw.
    out_dir : str or Path
        Folder for the files (created if needed).
    name : str
        Base name of the files (``NAME.tex``, ``NAME.tikz``, ``NAME.pdf``).
    build : bool or None
        Compile the PDF: ``None`` (default) when ``pdflatex`` is on ``PATH``,
        ``True`` always (an error without ``pdflatex``), ``False`` never.
    quiet : bool
        Hide pdflatex's output (it is shown when the compilation fails).

    Returns
    -------
    XDSMFiles
        The written paths.

    Raises
    ------
    FileNotFoundError
        With ``build=True`` when ``pdflatex`` is not on ``PATH``.
    RuntimeError
        When pdflatex fails (the message holds the end of its log).
    """
    if not re.fullmatch(r"[A-Za-z0-9_.-]+", name):
        raise ValueError(f"file base name {name!r} must be letters, digits, '_', '.', '-'")
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    pdflatex = shutil.which("pdflatex")
    if build is None:
        build = pdflatex is not None
    if build and pdflatex is None:
        raise FileNotFoundError(
            "pdflatex is not on PATH: install LaTeX (see daimyo_mdao.xdsm) or use build=False"
        )

    to_pyxdsm(architecture).write(name, build=False, outdir=str(out))
    tex, tikz, styles = out / f"{name}.tex", out / f"{name}.tikz", out / STYLE_FILE
    _localise_styles(tikz, styles)
    if architecture.title:
        tex.write_text(f"% {architecture.title}\n" + tex.read_text())
    pdf = _compile(pdflatex, tex, quiet) if build else None
    return XDSMFiles(tex=tex, tikz=tikz, styles=styles, pdf=pdf)


def _label(label: str | tuple[str, ...]) -> str | list[str]:
    return list(label) if isinstance(label, tuple) else label


def _localise_styles(tikz: Path, styles: Path) -> None:
    """Copy pyXDSM's style file next to the picture and point the picture at the copy."""
    import pyxdsm

    src = Path(pyxdsm.__file__).with_name(STYLE_FILE)
    shutil.copyfile(src, styles)
    text = tikz.read_text()
    text, n = re.subn(r'\\input\{"[^"]*diagram_styles"\}', r'\\input{"diagram_styles"}', text)
    if n != 1:
        raise RuntimeError(f"unexpected pyXDSM output in {tikz}: style input not found")
    tikz.write_text(text)


def _compile(pdflatex: str, tex: Path, quiet: bool) -> Path:
    cmd = [pdflatex, "-halt-on-error", "-interaction=nonstopmode", tex.name]
    proc = subprocess.run(cmd, cwd=tex.parent, capture_output=True, text=True)
    if proc.returncode != 0:
        raise RuntimeError(
            f"pdflatex failed on {tex} (exit {proc.returncode}):\n" + proc.stdout[-3000:]
        )
    if not quiet:
        print(proc.stdout)
    for ext in ("aux", "log", "fls", "fdb_latexmk"):
        tex.with_suffix(f".{ext}").unlink(missing_ok=True)
    return tex.with_suffix(".pdf")


@dataclass(frozen=True)
class ModelMatch:
    """Differences between an architecture and an OpenMDAO problem.

    Attributes
    ----------
    missing_in_model : tuple of str
        Blocks (other than the driver block) with no top-level subsystem of that name.
    missing_in_diagram : tuple of str
        Top-level subsystems with no block of that name.
    driver : str or None
        What is wrong with the problem's driver, ``None`` if nothing.
    order : str or None
        How the execution order differs from the diagram order, ``None`` if it matches.
    """

    missing_in_model: tuple[str, ...] = ()
    missing_in_diagram: tuple[str, ...] = ()
    driver: str | None = None
    order: str | None = None
    subsystems: tuple[str, ...] = field(default=(), compare=False)

    @property
    def ok(self) -> bool:
        """Whether model and diagram agree."""
        return not (self.missing_in_model or self.missing_in_diagram or self.driver or self.order)

    def __str__(self) -> str:
        """One line per difference, or ``model matches diagram``."""
        if self.ok:
            return "model matches diagram"
        lines = []
        if self.missing_in_model:
            lines.append("blocks missing in the model: " + ", ".join(self.missing_in_model))
        if self.missing_in_diagram:
            lines.append("subsystems missing in the diagram: " + ", ".join(self.missing_in_diagram))
        if self.driver:
            lines.append("driver: " + self.driver)
        if self.order:
            lines.append("order: " + self.order)
        return "\n".join(lines)


def check_model_matches(architecture: Architecture, problem: om.Problem) -> ModelMatch:
    """Compare an architecture's blocks with a problem's top-level subsystems and driver.

    Rules:

    * every block except ``architecture.driver`` must be a subsystem of
      ``problem.model``, and every subsystem a block. ``IndepVarComp``s and
      OpenMDAO's internal subsystems (names starting with ``_``, e.g.
      ``_auto_ivc``) are not compared: the XDSM draws design variables as data
      from the driver.
    * A top-level ``Group`` that is not a block itself but holds blocks among
      its direct children (e.g. a ``ParallelGroup`` around the missions) is a
      transparent container: its children are compared instead.
    * The blocks must run in diagram order (the subsystems' order, with
      containers expanded, restricted to the blocks).
    * With ``architecture.driver`` set, the problem's driver must not be the
      plain ``om.Driver``; with ``architecture.driver_class`` set, its class
      name must be that.

    The problem is set up (``problem.setup()``) when its model has no
    subsystems yet, since a ``Group.setup`` may add them only then.

    Parameters
    ----------
    architecture : Architecture
        The description the diagram is drawn from.
    problem : om.Problem
        The assembled problem.

    Returns
    -------
    ModelMatch
        The differences (``.ok`` when there are none).
    """
    blocks = set(architecture.subsystem_names)
    names = _top_level(problem, blocks)
    if not names:
        problem.setup()
        names = _top_level(problem, blocks)
    present = set(names)
    missing_in_model = tuple(b for b in architecture.subsystem_names if b not in present)
    missing_in_diagram = tuple(n for n in names if n not in blocks)
    driver_msg = None
    if architecture.driver is not None:
        cls = type(problem.driver)
        if cls is Driver:
            driver_msg = (f"block {architecture.driver!r} stands for an optimizer, but the "
                          "problem has the plain om.Driver")
        elif architecture.driver_class and cls.__name__ != architecture.driver_class:
            driver_msg = (f"block {architecture.driver!r} is a {architecture.driver_class}, "
                          f"the problem's driver is a {cls.__name__}")
    expected = [b for b in architecture.subsystem_names if b in present]
    actual = [n for n in names if n in blocks]
    order_msg = None
    if expected != actual:
        order_msg = "model runs " + ", ".join(actual) + "; diagram: " + ", ".join(expected)
    return ModelMatch(missing_in_model, missing_in_diagram, driver_msg, order_msg,
                      subsystems=tuple(names))


def _top_level(problem: om.Problem, blocks: set[str]) -> list[str]:
    """Top-level subsystem names in execution order, containers of blocks expanded."""
    names: list[str] = []
    for sub in _children(problem.model):
        names.extend(_names_of(sub, blocks))
    return names


def _children(group: om.Group) -> list:
    subs = list(group.system_iter(recurse=False))
    if not subs:
        # Before setup the statically added subsystems are only in the static table.
        static = getattr(group, "_static_subsystems_allprocs", None) or {}
        subs = [info.system for info in static.values()]
    return subs


def _names_of(system, blocks: set[str]) -> list[str]:
    if system.name.startswith("_") or isinstance(system, om.IndepVarComp):
        return []
    if system.name not in blocks and isinstance(system, om.Group):
        children = _children(system)
        if any(child.name in blocks for child in children):
            inner: list[str] = []
            for child in children:
                inner.extend(_names_of(child, blocks))
            return inner
    return [system.name]
