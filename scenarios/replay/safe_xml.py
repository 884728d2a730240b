"""XML of recordings and maps, parsed with ``defusedxml``: a file that declares entities (the
"billion laughs" expansion) or external references is refused, so a hostile file cannot
exhaust memory or read other files. Errors name the file."""

from __future__ import annotations

import xml.etree.ElementTree as ET
from pathlib import Path

import defusedxml.ElementTree as SafeET
from defusedxml import DefusedXmlException

from scenarios.replay.table import ReplayFormatError


def parse(path: Path) -> ET.Element:
    """The root element of ``path`` (UTF-8 with or without a byte-order mark, or the encoding
    its XML declaration names); :class:`ReplayFormatError` when it is not well-formed or
    declares entities or external references."""
    try:
        root: ET.Element = SafeET.parse(path).getroot()
    except DefusedXmlException as err:
        raise ReplayFormatError(f"{path}: refused: the XML declares entities or external "
                                f"references ({type(err).__name__}: {err}); recordings need "
                                "none") from None
    except ET.ParseError as err:
        raise ReplayFormatError(f"{path}: not well-formed XML ({err})") from None
    return root
