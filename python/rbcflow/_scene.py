"""A Case (or a path) as the compiled core's Scene."""
from . import _core
from ._run import Case


def scene(case):
    """The _core.Scene of a Case, a path, or a Scene; raises CaseError on bad input."""
    if isinstance(case, _core.Scene):
        return case
    if not isinstance(case, Case):
        case = Case(case)
    return _core.read_case(str(case.path), case.settings())
