"""The architecture description: validation, and the tail-sitter's XDSM as data."""

import pytest

from daimyo_mdao.architecture import Architecture, Block, DataFlow
from daimyo_mdao.errors import BadInputError
from daimyo_mdao.problems.tailsitter_architecture import (
    MISSION_NAMES,
    TAILSITTER_ARCHITECTURE,
    mission_subsystem_names,
    outer_subsystem_names,
)

ARCH = TAILSITTER_ARCHITECTURE

EXPECTED_SUBSYSTEMS = (
    "geometry", "aero",
    "bc_cruise", "ocp_cruise", "bc_turn", "ocp_turn",
    "bc_takeoff", "ocp_takeoff", "bc_landing", "ocp_landing",
    "tuning", "flight", "up",
)


def _small(**kw):
    blocks = (Block("opt", "O", "optimization"), Block("a", "A", "function"),
              Block("b", "B", "function"))
    args = dict(blocks=blocks, flows=(DataFlow("opt", "a", "x"), DataFlow("a", "b", "y")),
                process_chains=(("opt", "a", "b", "opt"),), driver="opt")
    args.update(kw)
    return Architecture(**args)


# ---------------------------------------------------------------- validation

def test_valid_small_architecture():
    arch = _small()
    assert arch.block_names == ("opt", "a", "b")
    assert arch.subsystem_names == ("a", "b")
    assert arch.position("b") == 2
    assert [f.target for f in arch.outputs_of("a")] == ["b"]
    assert [f.source for f in arch.inputs_of("a")] == ["opt"]


def test_unknown_block_in_flow_is_an_error():
    with pytest.raises(BadInputError, match="unknown target block 'c'"):
        _small(flows=(DataFlow("a", "c", "z"),))
    with pytest.raises(BadInputError, match="unknown source block 'zz'"):
        _small(flows=(DataFlow("zz", "a", "z"),))


def test_unknown_block_in_chain_is_an_error():
    with pytest.raises(BadInputError, match="unknown block 'q'"):
        _small(process_chains=(("opt", "q"),))
    with pytest.raises(BadInputError, match="at least two"):
        _small(process_chains=(("opt",),))


def test_duplicate_blocks_and_flows_are_errors():
    with pytest.raises(BadInputError, match="duplicate block name 'a'"):
        _small(blocks=(Block("opt", "O", "optimization"), Block("a", "A", "function"),
                       Block("a", "A2", "function")), flows=(), process_chains=())
    with pytest.raises(BadInputError, match="two data flows"):
        _small(flows=(DataFlow("a", "b", "y"), DataFlow("a", "b", "z")))


def test_bad_blocks_and_flows():
    with pytest.raises(BadInputError, match="unknown kind"):
        Block("a", "A", "spreadsheet")
    with pytest.raises(BadInputError, match="letters, digits"):
        Block("a-b", "A", "function")
    with pytest.raises(BadInputError, match="letters, digits"):
        Block("1a", "A", "function")
    with pytest.raises(BadInputError, match="source or a target"):
        DataFlow(None, None, "x")
    with pytest.raises(BadInputError, match="to itself"):
        DataFlow("a", "a", "x")
    with pytest.raises(BadInputError, match="empty label"):
        DataFlow("a", "b", "")


def test_driver_must_be_a_driver_block():
    with pytest.raises(BadInputError, match="kind 'function'"):
        _small(driver="a")
    with pytest.raises(BadInputError, match="is not a block"):
        _small(driver="nope")


def test_inputs_outputs_and_feedback():
    arch = _small(flows=(DataFlow(None, "opt", "x0"), DataFlow("opt", "a", "x"),
                         DataFlow("b", "opt", "f"), DataFlow("opt", None, "x*")))
    assert [f.is_input for f in arch.flows] == [True, False, False, False]
    assert arch.flows[-1].is_output
    assert [(f.source, f.target) for f in arch.feedback_flows()] == [("b", "opt")]


def test_labels_given_as_lists_become_tuples():
    block = Block("a", ["l1", "l2"], "function")
    assert block.label == ("l1", "l2")
    hash(block)  # frozen and hashable


# ---------------------------------------------------------------- the tail-sitter architecture

def test_block_names_are_the_model_subsystems():
    assert outer_subsystem_names() == EXPECTED_SUBSYSTEMS
    assert ARCH.driver == "bo"
    assert ARCH.block_names == ("bo",) + EXPECTED_SUBSYSTEMS
    assert ARCH.block("bo").kind == "optimization"
    assert ARCH.driver_class == "DaimyoBODriver"


def test_every_flow_endpoint_is_a_block():
    names = set(ARCH.block_names)
    for flow in ARCH.flows:
        for end in (flow.source, flow.target):
            assert end is None or end in names
    for chain in ARCH.process_chains:
        assert set(chain) <= names


def test_every_block_is_on_a_process_chain_and_fed_with_data():
    on_chain = {name for chain in ARCH.process_chains for name in chain}
    assert on_chain == set(ARCH.block_names)
    for name in EXPECTED_SUBSYSTEMS:
        assert ARCH.inputs_of(name), f"{name} receives no data"
    # Everything but the final outputs leads back to the driver: each block feeds another.
    for name in EXPECTED_SUBSYSTEMS:
        assert any(f.target is not None for f in ARCH.outputs_of(name)), name


def _edges():
    return {(f.source, f.target) for f in ARCH.flows}


def test_data_flows_follow_the_paper_xdsm():
    edges = _edges()
    assert ("bo", "geometry") in edges
    assert ("geometry", "aero") in edges
    for mission in MISSION_NAMES:
        bc, ocp = mission_subsystem_names(mission)
        for src in ("geometry", "aero"):          # K's, mass, inertia
            assert (src, bc) in edges and (src, ocp) in edges
        assert (bc, ocp) in edges                 # boundary conditions
        assert (ocp, "tuning") in edges and (ocp, "flight") in edges  # references
        assert (None, bc) in edges                # mission specification
    for tgt in ("tuning", "flight"):
        assert ("geometry", tgt) in edges and ("aero", tgt) in edges
    assert ("tuning", "flight") in edges          # gains
    assert ("flight", "up") in edges              # per-sample integrals
    assert ("up", "bo") in edges                  # mean and variance
    # The only feedback in the outer loop is the objectives going back to the BO.
    assert [(f.source, f.target) for f in ARCH.feedback_flows()] == [("up", "bo")]


def test_surrogates_carry_a_hat_and_gains_a_star():
    surr = next(f for f in ARCH.flows if (f.source, f.target) == ("aero", "flight"))
    text = " ".join(surr.label)
    for coeff in (r"\hat{C}_\text{X}", r"\hat{C}_\phi", r"\hat{C}_\psi"):
        assert coeff in text
    lf = next(f for f in ARCH.flows if (f.source, f.target) == ("aero", "bc_cruise"))
    assert r"\hat" not in lf.label                # the LF K's are not GP-modelled
    gains = next(f for f in ARCH.flows if (f.source, f.target) == ("tuning", "flight"))
    assert gains.label == r"\mathbf{k}_*"


def test_mission_subsystem_names():
    assert mission_subsystem_names("takeoff") == ("bc_takeoff", "ocp_takeoff")
    with pytest.raises(KeyError, match="unknown mission"):
        mission_subsystem_names("hover")
