"""One declaration per name (issue 29.1): a law's and a top's parameter names are written once,
in their ParameterSpecs, and the kernel's columns tuples are derived from them; what the string's
linear part needs of a law or a top is declared on it, so no law's name or top's kind appears
outside drillmc/laws/ and drillmc/tops/."""

from __future__ import annotations

import ast
import pickle
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from drillmc.laws import LAWS
from drillmc.models.chain import SPEED, Chain
from drillmc.sensors import CHANNELS
from drillmc.spec import columns, positive
from drillmc.tops import TOPS
from drillmc.tops.base import Linear

SRC = Path(__file__).resolve().parents[1] / "src" / "drillmc"


@pytest.mark.parametrize("declared", [*LAWS.values(), *TOPS.values()], ids=repr)
def test_the_columns_tuple_is_the_parameters_names(declared):
    names = tuple(p.name for p in declared.parameters)
    classes = [declared.columns]
    if getattr(declared, "modes", None) is not None:
        classes.append(declared.modes.columns)
    for cls in classes:
        assert cls._fields == names
        assert pickle.loads(pickle.dumps(cls)) is cls  # numba's cache finds it by name again
    index = {name: 10 + j for j, name in enumerate(names)}
    assert tuple(declared.column_tuple(index)) == tuple(index[n] for n in names)


def test_the_pi_modes_columns_are_another_class_with_the_same_fields():
    pi = TOPS["pi"]
    assert pi.modes.columns is not pi.columns
    assert pi.modes.columns.__name__ != pi.columns.__name__
    assert pi.modes.columns._fields == pi.columns._fields


def test_a_columns_tuple_that_disagrees_with_the_parameters_is_refused():
    law = LAWS["field"]
    swapped = columns("SwappedColumns", (*law.parameters[1::-1], *law.parameters[2:]), __name__)
    with pytest.raises(ValueError, match="fields"):
        replace(law, columns=swapped)
    top = TOPS["pi"]
    with pytest.raises(ValueError, match="fields"):
        replace(top, modes=replace(top.modes, columns=TOPS["torque"].columns))


def test_a_law_and_a_top_declare_their_linear_part():
    with pytest.raises(ValueError, match="zero_slope"):
        replace(LAWS["field"], zero_slope=None)
    with pytest.raises(ValueError, match="linear"):
        replace(TOPS["torque"], linear=None)
    with pytest.raises(ValueError, match="linear"):
        replace(TOPS["speed"], linear=Linear("J_0", "c_r"))
    with pytest.raises(ValueError, match="integral"):
        replace(TOPS["torque"], linear=Linear("J_0", "c_r", integral="T_m"))


def test_a_new_law_and_top_need_no_edit_of_the_chain():
    """A law and a top the chain has never heard of, named differently from every registered
    one: their declarations alone give the linear part and the step-size check's terms."""
    law = replace(
        LAWS["field"],
        name="other",
        zero_slope=lambda values, A, B: 7.0 * A,
        zero_slope_term=("a_1", "7 WOB"),
    )
    torque = TOPS["torque"]
    spec = positive("J_t", "kg m2", "another top's inertia", 1.0)
    params = (spec, *torque.parameters[1:])
    top = replace(
        torque,
        kind="other",
        parameters=params,
        columns=columns("OtherColumns", params, __name__),
        linear=Linear("J_t", "c_r", gain="T_m"),
    )
    chain = Chain(n=2, law=law, top=top)
    values = {p.name: 2.0 for p in chain.parameters} | {"WOB1": 3.0, "WOB2": 5.0}
    A = chain.linear_rates(values)
    bit = 2 * chain.n - 1
    assert A[bit, bit] == -(2.0 + 2.0 + 35.0) / 2.0  # c_2, c_b and the law's 7 * max(WOB)
    top_row = 2 * chain.n
    assert A[top_row, top_row] == -(2.0 + 2.0) / 2.0 - 2.0 / 2.0  # c_r + c_1, then the gain
    terms = {(names, what) for _, names, what in chain.rate_terms(values)}
    assert {
        (("a_1", "J_2"), "law"),
        (("c_r", "J_t"), "damping"),
        (("T_m", "J_t"), "gain"),
    } <= terms
    m, _, _ = chain.pencil(values)
    assert np.array_equal(m, [2.0, 2.0, 2.0])


def _literals(path: Path) -> set[str]:
    """The string constants of a module that are not docstrings."""
    tree = ast.parse(path.read_text())
    docstrings = {
        id(node.body[0].value)
        for node in ast.walk(tree)
        if isinstance(node, (ast.Module, ast.ClassDef, ast.FunctionDef))
        and node.body
        and isinstance(node.body[0], ast.Expr)
    }
    return {
        node.value
        for node in ast.walk(tree)
        if isinstance(node, ast.Constant)
        and isinstance(node.value, str)
        and id(node) not in docstrings
    }


def test_no_law_name_or_top_kind_outside_laws_and_tops():
    # "speed" is also the name of the chain's trajectory of every inertia's speed, and "torque"
    # and "speed" the sensors' channels (drillmc.sensors.CHANNELS)
    names = (set(LAWS) | set(TOPS)) - {SPEED.name, *CHANNELS}
    files = [p for p in SRC.rglob("*.py") if p.parent.name not in ("laws", "tops")]
    found = {(p.relative_to(SRC).as_posix(), s) for p in files for s in _literals(p) & names}
    assert not found
