"""ShapeNet part's 16 categories and their 50 parts (global part ids), in the
order of ``synsetoffset2category.txt``; a category's index is its place here."""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

#: Category name -> its global part ids.
CATEGORY_PARTS: dict[str, range] = {
    "Airplane": range(0, 4),
    "Bag": range(4, 6),
    "Cap": range(6, 8),
    "Car": range(8, 12),
    "Chair": range(12, 16),
    "Earphone": range(16, 19),
    "Guitar": range(19, 22),
    "Knife": range(22, 24),
    "Lamp": range(24, 28),
    "Laptop": range(28, 30),
    "Motorbike": range(30, 36),
    "Mug": range(36, 38),
    "Pistol": range(38, 41),
    "Rocket": range(41, 44),
    "Skateboard": range(44, 47),
    "Table": range(47, 50),
}
CATEGORIES: list[str] = list(CATEGORY_PARTS)
NUM_CATEGORIES = len(CATEGORIES)
NUM_PARTS = 50


def category_of_part() -> npt.NDArray[np.int64]:
    """(50,) the category index of every global part id."""
    owner = np.empty(NUM_PARTS, dtype=np.int64)
    for index, parts in enumerate(CATEGORY_PARTS.values()):
        owner[parts.start : parts.stop] = index
    return owner
