"""Which labels of an input are ground truth in the network's classes.

An S3DIS room's labels are S3DIS class numbers: they are scored by class name
against the network's classes. A scan file's labels are the file's own codes (a
LAS classification holds ASPRS codes, 2 ground, 6 building; a PLY ``label`` or
``class`` property, a text or npy column hold whatever their writer chose): read
as the network's classes they would give a meaningless accuracy, so they are
scored only through a :class:`LabelMap` the user gives (``--label-map``).

Points whose label maps to no class of the network are left out of the scores
(truth ``-1``), and the summary says how many points were scored.
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import numpy.typing as npt

#: ``--label-map identity``: the file's codes are the network's class numbers.
IDENTITY = "identity"
#: Truth of a point that is not scored.
UNSCORED = -1
#: Label codes a scene can carry (scene labels are uint8).
CODES = 256


@dataclass(frozen=True, eq=False)
class LabelMap:
    """From a file's label codes to the network's class numbers.

    Attributes:
        table: int64 (256,): the class of each code, ``UNSCORED`` for codes not mapped.
        source: ``identity`` or the map file (recorded in each summary).
    """

    table: npt.NDArray[np.int64]
    source: str

    @classmethod
    def identity(cls, num_classes: int) -> LabelMap:
        table = np.full(CODES, UNSCORED, np.int64)
        table[: min(num_classes, CODES)] = np.arange(min(num_classes, CODES))
        return cls(table, IDENTITY)

    @classmethod
    def read(cls, path: str | os.PathLike[str], class_names: list[str]) -> LabelMap:
        """A map file: JSON or YAML, ``{code: class}`` with codes 0-255 and each class
        a name of the network's classes, its number, or null (not scored). Codes
        not listed are not scored.

        Raises:
            FileNotFoundError: no such file.
            ValueError: not a mapping, a code out of 0-255, or a class the network
                does not have, naming the file and the entry.
        """
        path = Path(path)
        text = path.read_text()
        try:
            if path.suffix.lower() in (".yaml", ".yml"):
                import yaml

                entries = yaml.safe_load(text)
            else:
                entries = json.loads(text)
        except ValueError as error:  # json.JSONDecodeError and yaml.YAMLError's parse errors
            raise ValueError(f"--label-map {path}: not valid {path.suffix.lstrip('.') or 'JSON'}: {error}") from error
        if not isinstance(entries, dict):
            raise ValueError(f"--label-map {path}: expected a mapping {{code: class name}}, got {type(entries).__name__}")
        table = np.full(CODES, UNSCORED, np.int64)
        for key, value in entries.items():
            try:
                code = int(key)
            except (TypeError, ValueError):
                code = -1
            if not 0 <= code < CODES:
                raise ValueError(f"--label-map {path}: code {key!r} is not a label code 0-255")
            if value is None:
                continue
            if isinstance(value, str) and value in class_names:
                table[code] = class_names.index(value)
            elif isinstance(value, int) and not isinstance(value, bool) and 0 <= value < len(class_names):
                table[code] = value
            else:
                raise ValueError(
                    f"--label-map {path}: code {code} maps to {value!r}, which is not one of the network's "
                    f"classes ({', '.join(class_names)}) or their numbers 0-{len(class_names) - 1}"
                )
        return cls(table, str(path))

    @classmethod
    def from_option(cls, value: str | os.PathLike[str] | None, class_names: list[str]) -> LabelMap | None:
        """``--label-map``: None, ``identity`` or a map file."""
        if value is None:
            return None
        if str(value) == IDENTITY:
            return cls.identity(len(class_names))
        return cls.read(value, class_names)

    def apply(self, codes: npt.ArrayLike) -> npt.NDArray[np.int64]:
        """The class of each code (``UNSCORED`` where it maps to none)."""
        codes = np.asarray(codes)
        if codes.size and (int(codes.min()) < 0 or int(codes.max()) >= CODES):
            raise ValueError(f"label codes must be 0-{CODES - 1}, got {int(codes.min())}-{int(codes.max())}")
        return self.table[codes.astype(np.int64)]


def truth_rule(from_s3dis: bool, class_names: list[str], label_map: LabelMap | None) -> tuple[LabelMap | None, str]:
    """How an input's labels become ground truth, and the note its summary keeps.

    Args:
        from_s3dis: the input is an S3DIS room (folder or ``.room``): its labels
            are S3DIS classes, scored by name (classes the network lacks are not).
        class_names: the network's classes.
        label_map: the user's map for scan files, or None.

    Returns:
        ``(rule, note)``: the map to apply (None: the labels are not scored) and
        where the truth came from or why it was not scored.
    """
    if from_s3dis:
        from contextnet3d.s3dis import CLASSES

        table = np.full(CODES, UNSCORED, np.int64)
        for code, name in enumerate(CLASSES):
            if name in class_names:
                table[code] = class_names.index(name)
        if (table == UNSCORED).all():
            return None, "the room's S3DIS classes are none of the network's classes"
        return LabelMap(table, "S3DIS classes, by name"), "S3DIS classes, by name"
    if label_map is None:
        return None, (
            "the file's labels are its own codes (a LAS classification, a PLY label property), not the network's "
            f"{len(class_names)} classes; pass --label-map identity when they are its class numbers, or "
            "--label-map MAP.json mapping each code to a class name"
        )
    return label_map, f"--label-map {label_map.source}"
