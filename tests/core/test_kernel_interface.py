"""kernels.h, the one declaration of the compiled kernels' interface, as native.py and the FMUs read it."""

import re

import pytest

from vscmg.core import kernel_interface, native
from vscmg.core.dynamics import StateLayout
from vscmg.core.kernel_interface import Layout

SOURCE = native.SOURCE.read_text()


def test_every_exported_function_of_kernels_c_is_declared_in_the_header():
    """kernels.c includes the header, so the compiler holds their prototypes equal; here: none is missing."""
    defined = set(re.findall(r"^(?:int|void) (vscmg_\w+)\(", SOURCE, flags=re.M))
    assert defined == set(native.INTERFACE.functions)
    assert '#include "kernels.h"' in SOURCE
    assert not re.search(r"^\s*enum\b|^#define (?:MAX_|STEP_|CONTROL_|POINTING_)", SOURCE, flags=re.M), \
        "a status code or limit defined in kernels.c instead of kernels.h"


def test_the_layouts_match_the_python_core():
    layouts = native.INTERFACE.layouts
    for n in (3, 4, 6):
        assert layouts["STATE"].size(n) == StateLayout(n).size
        assert layouts["CONSTANTS"].size(n) == 6 + 13 * n
        assert layouts["CONTROLLER_INPUTS"].slices(n)["Omega_m"] == slice(18 + 2 * n, 18 + 3 * n)
    assert layouts["PLANT_OUTPUTS"].fields_for(4)[:3] == [("beta", 4), ("omega", 3), ("gamma", 4)]
    assert native.MAX_UNITS == native.INTERFACE.constants["MAX_UNITS"] == 64


def test_a_layout_mismatch_is_named():
    layout = Layout("PLANT_OUTPUTS", (("beta", 4), ("omega", 3)))
    with pytest.raises(RuntimeError, match=r"Plant outputs does not match .*VSCMG_PLANT_OUTPUTS_LAYOUT"):
        layout.check([("omega", 3), ("beta", 4)], 4, "Plant outputs")
    layout.check([("beta", 4), ("omega", 3)], 4, "Plant outputs")


def test_an_argument_the_bindings_cannot_pass_is_refused_with_its_line(tmp_path):
    header = tmp_path / "kernels.h"
    header.write_text("#define VSCMG_ANSWER 42\nint vscmg_f(int n, float x);\n")
    with pytest.raises(ValueError, match=r"kernels.h:2: argument 'float x' is not int, double or a pointer"):
        kernel_interface.read(header)
