"""A plain-data description of an MDAO architecture: blocks, data flows and process chains.

The description is the single source both for the assembled OpenMDAO model
(which names its subsystems after the blocks) and for the XDSM diagram
(:mod:`daimyo_mdao.xdsm`), so that the two cannot drift apart. Nothing here
knows about a particular application.

Conventions
-----------
* A :class:`Block` is one entry on the XDSM diagonal. Its ``kind`` selects the
  pyXDSM node style (:data:`BLOCK_KINDS`).
* A :class:`DataFlow` goes from one block to another. ``source=None`` marks an
  input of the whole architecture (drawn in the top row, above ``target``);
  ``target=None`` marks a final output (drawn in the left column, beside
  ``source``). At most one flow per ordered pair of endpoints is allowed,
  because the XDSM has one off-diagonal cell per pair.
* A process chain is a sequence of block names along which the process
  (execution order) runs; repeat the first name at the end for a loop.
* ``driver`` names the block that stands for the problem's driver (the
  outermost optimizer); every other block stands for a top-level subsystem of
  the model.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from daimyo_mdao.errors import BadInputError

#: Block kinds and the pyXDSM style each maps to (see :mod:`pyxdsm.XDSM`).
BLOCK_KINDS: dict[str, str] = {
    "optimization": "Optimization",
    "suboptimization": "SubOptimization",
    "function": "Function",
    "implicit_function": "ImplicitFunction",
    "group": "Group",
    "implicit_group": "ImplicitGroup",
    "solver": "MDA",
    "doe": "DOE",
    "metamodel": "Metamodel",
}

#: Kinds that stand for something with a driver of its own (an optimizer or a DOE).
DRIVER_KINDS: frozenset[str] = frozenset({"optimization", "suboptimization", "doe"})


@dataclass(frozen=True)
class Block:
    r"""One block of the architecture (a diagonal entry of the XDSM).

    Parameters
    ----------
    name : str
        Identifier; also the name of the model's subsystem (or of the driver)
        the block stands for. Letters, digits and underscores, starting with a
        letter (a valid OpenMDAO subsystem name and TikZ node name).
    label : str or tuple of str
        LaTeX math-mode text shown in the block; a tuple gives one line each.
        Use ``\text{...}`` for upright words.
    kind : str
        One of :data:`BLOCK_KINDS`.
    stack : bool
        Draw the block stacked (several instances run in parallel).
    """

    name: str
    label: str | tuple[str, ...]
    kind: str
    stack: bool = False

    def __post_init__(self):
        """Check the name and the kind."""
        if not _is_identifier(self.name):
            raise BadInputError(
                f"block name {self.name!r} must be letters, digits and underscores, "
                "starting with a letter"
            )
        if self.kind not in BLOCK_KINDS:
            raise BadInputError(
                f"block {self.name!r}: unknown kind {self.kind!r}; choose one of "
                + ", ".join(sorted(BLOCK_KINDS))
            )
        if isinstance(self.label, list):
            object.__setattr__(self, "label", tuple(self.label))
        if not self.label:
            raise BadInputError(f"block {self.name!r}: empty label")


@dataclass(frozen=True)
class DataFlow:
    """Data passed from one block to another (an off-diagonal entry of the XDSM).

    Parameters
    ----------
    source : str or None
        Name of the producing block; ``None`` for an input of the architecture.
    target : str or None
        Name of the consuming block; ``None`` for a final output.
    label : str or tuple of str
        LaTeX math-mode text naming the data; a tuple gives one line each.
    """

    source: str | None
    target: str | None
    label: str | tuple[str, ...]

    def __post_init__(self):
        """Check that the flow has at least one block endpoint and a label."""
        if self.source is None and self.target is None:
            raise BadInputError("a data flow needs a source or a target block")
        if self.source is not None and self.source == self.target:
            raise BadInputError(f"data flow from block {self.source!r} to itself")
        if isinstance(self.label, list):
            object.__setattr__(self, "label", tuple(self.label))
        if not self.label:
            raise BadInputError(f"data flow {self.source!r} -> {self.target!r}: empty label")

    @property
    def is_input(self) -> bool:
        """Whether the flow is an input of the whole architecture."""
        return self.source is None

    @property
    def is_output(self) -> bool:
        """Whether the flow is a final output of the architecture."""
        return self.target is None


@dataclass(frozen=True)
class Architecture:
    """Blocks, data flows and process chains of an MDAO architecture.

    Parameters
    ----------
    blocks : tuple of Block
        In diagram (diagonal) order, which is the execution order.
    flows : tuple of DataFlow
        Data flows between blocks, inputs and outputs.
    process_chains : tuple of tuple of str
        Sequences of block names along which the process runs.
    driver : str or None
        Name of the block that stands for the problem's driver, or ``None``.
    driver_class : str or None
        Class name the problem's driver must have (checked by
        :func:`daimyo_mdao.xdsm.check_model_matches`), or ``None`` for any
        driver other than the plain ``om.Driver``.
    title : str
        Short title (used in file headers).

    Raises
    ------
    BadInputError
        On duplicate block names, a flow or chain naming an unknown block, two
        flows between the same endpoints, a chain shorter than two blocks, or a
        driver block that is not of a driver kind.
    """

    blocks: tuple[Block, ...]
    flows: tuple[DataFlow, ...] = ()
    process_chains: tuple[tuple[str, ...], ...] = ()
    driver: str | None = None
    driver_class: str | None = None
    title: str = ""
    _index: dict[str, int] = field(default=None, init=False, repr=False, compare=False)

    def __post_init__(self):
        """Normalise sequences to tuples and validate the description."""
        object.__setattr__(self, "blocks", tuple(self.blocks))
        object.__setattr__(self, "flows", tuple(self.flows))
        object.__setattr__(
            self, "process_chains", tuple(tuple(chain) for chain in self.process_chains)
        )
        if not self.blocks:
            raise BadInputError("an architecture needs at least one block")
        index: dict[str, int] = {}
        for i, block in enumerate(self.blocks):
            if not isinstance(block, Block):
                raise BadInputError(f"blocks[{i}] is a {type(block).__name__}, not a Block")
            if block.name in index:
                raise BadInputError(f"duplicate block name {block.name!r}")
            index[block.name] = i
        object.__setattr__(self, "_index", index)

        seen: set[tuple[str | None, str | None]] = set()
        for flow in self.flows:
            if not isinstance(flow, DataFlow):
                raise BadInputError(f"flow {flow!r} is not a DataFlow")
            for end, role in ((flow.source, "source"), (flow.target, "target")):
                if end is not None and end not in index:
                    raise BadInputError(
                        f"data flow {flow.source!r} -> {flow.target!r}: unknown {role} "
                        f"block {end!r}; known blocks: {', '.join(index)}"
                    )
            key = (flow.source, flow.target)
            if key in seen:
                raise BadInputError(
                    f"two data flows {flow.source!r} -> {flow.target!r}; merge their labels"
                )
            seen.add(key)

        for chain in self.process_chains:
            if len(chain) < 2:
                raise BadInputError(f"process chain {chain!r} needs at least two blocks")
            for name in chain:
                if name not in index:
                    raise BadInputError(
                        f"process chain {chain!r}: unknown block {name!r}"
                    )
            for a, b in zip(chain[:-1], chain[1:]):
                if a == b:
                    raise BadInputError(f"process chain {chain!r} repeats {a!r} in a row")

        if self.driver is not None:
            if self.driver not in index:
                raise BadInputError(f"driver block {self.driver!r} is not a block")
            kind = self.blocks[index[self.driver]].kind
            if kind not in DRIVER_KINDS:
                raise BadInputError(
                    f"driver block {self.driver!r} has kind {kind!r}; use one of "
                    + ", ".join(sorted(DRIVER_KINDS))
                )

    @property
    def block_names(self) -> tuple[str, ...]:
        """Names of all blocks, in diagram order."""
        return tuple(b.name for b in self.blocks)

    @property
    def subsystem_names(self) -> tuple[str, ...]:
        """Names of the blocks that stand for model subsystems (all but the driver)."""
        return tuple(b.name for b in self.blocks if b.name != self.driver)

    def block(self, name: str) -> Block:
        """Return the block called ``name``.

        Raises
        ------
        KeyError
            If there is no such block.
        """
        try:
            return self.blocks[self._index[name]]
        except KeyError:
            raise KeyError(f"no block {name!r}; known blocks: {', '.join(self._index)}") from None

    def position(self, name: str) -> int:
        """Diagonal position (0-based) of the block called ``name``."""
        return self._index[name]

    def inputs_of(self, name: str) -> tuple[DataFlow, ...]:
        """Return the data flows (architecture inputs included) ending at block ``name``."""
        self.block(name)
        return tuple(f for f in self.flows if f.target == name)

    def outputs_of(self, name: str) -> tuple[DataFlow, ...]:
        """Return the data flows (final outputs included) starting at block ``name``."""
        self.block(name)
        return tuple(f for f in self.flows if f.source == name)

    def feedback_flows(self) -> tuple[DataFlow, ...]:
        """Flows between blocks that go against the diagram order (below the diagonal)."""
        return tuple(
            f for f in self.flows
            if f.source is not None and f.target is not None
            and self._index[f.source] > self._index[f.target]
        )


def _is_identifier(name: str) -> bool:
    return (
        isinstance(name, str) and bool(name) and name[0].isascii() and name[0].isalpha()
        and all(ch.isascii() and (ch.isalnum() or ch == "_") for ch in name)
    )
