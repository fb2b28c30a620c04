"""The variable tables of ``docs/fmu-interfaces.md``, generated from the interface tables.

Every FMU's section of the page (from its heading ``## `<name>``` to the next heading) is
written here from :data:`ehsfmu.models.interfaces.INTERFACES`: its description, a table of
every variable (name, value reference, causality, type, unit, default, description with the
allowed range) and the value reference of the FMI 3.0 independent variable ``time``, the
number of the FMU's variables (:func:`ehsfmu.fmi.model_description.fmi3_model_description`
gives it the first value reference after the table). A test checks the page against this
module; ``python -m ehsfmu.fmi.interface_docs docs/fmu-interfaces.md`` rewrites it.
"""
from __future__ import annotations

import re
import sys
from pathlib import Path

from ..models.interfaces import INTERFACES, Interface, Variable

__all__ = ["variable_table", "interface_section", "updated_page"]

_HEADER = ("| name | value reference | causality | type | unit | default | description |\n"
           "|---|---:|---|---|---|---|---|")
#: The heading that follows the FMUs' sections on the page (a new FMU's section goes before it).
_AFTER_SECTIONS = "## Chamber-volume limit of the plants"


def _default(variable: Variable) -> str:
    if variable.type == "Boolean":
        return "true" if variable.start else "false"
    if variable.type == "Integer":
        return str(int(variable.start))
    return format(float(variable.start), ".6g")


def variable_table(interface: Interface) -> str:
    """The Markdown table of every variable of one FMU, in value-reference order."""
    rows = [f"| `{v.name}` | {reference} | {v.causality} | {v.type} | {v.unit or '-'} | {_default(v)} | "
            f"{v.description} |" for reference, v in enumerate(interface.variables())]
    return "\n".join([_HEADER, *rows])


def interface_section(interface: Interface) -> str:
    """The page's section of one FMU: heading, description, table, FMI 3.0's ``time``."""
    description = interface.description if interface.description.endswith(".") else interface.description + "."
    return (f"## `{interface.name}`\n\n{description}\n\n{variable_table(interface)}\n\n"
            f"In the FMI 3.0 edition the independent variable `time` [s] has value reference "
            f"{len(interface.variables())}.\n")


def updated_page(page: str) -> str:
    """``page`` with every FMU's section generated anew; a missing one is added before the sections' end."""
    for interface in INTERFACES.values():
        section = interface_section(interface)
        match = re.search(rf"^## `{interface.name}`\s*$", page, re.M)
        if match is None:
            end = page.index(_AFTER_SECTIONS)
            page = page[:end] + section + "\n" + page[end:]
            continue
        following = re.search(r"^#{1,2} ", page[match.end():], re.M)
        end = match.end() + following.start() if following else len(page)
        page = page[:match.start()] + section + ("\n" if following else "") + page[end:]
    return page


if __name__ == "__main__":  # python -m ehsfmu.fmi.interface_docs docs/fmu-interfaces.md
    path = Path(sys.argv[1])
    path.write_text(updated_page(path.read_text()))
