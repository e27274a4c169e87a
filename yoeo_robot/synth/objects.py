"""The catalogue of procedural articulated object categories and :func:`generate_object`.

Object frame (every category): z up, resting on z = 0, the front facing -y, the footprint
centred on the z axis at rest. Each category lists the part classes it can contain
(:data:`CATEGORY_CLASSES`); one object holds a random subset of them.

Two varieties (:data:`VARIETIES`): ``classic`` draws exactly the objects the shipped
checkpoint was trained on (the simulated lab uses it too), ``wide`` broadens them: doors
hinged on every side the furniture allows, flush and overlay, more handle, knob and button
styles, broader sizes and aspect ratios, and the whole object scaled by 0.8-1.25.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from yoeo_robot.errors import InputError, RuntimeFailure
from yoeo_robot.parts import CLASS_NAMES
from yoeo_robot.synth.appliances import build_microwave, build_oven, build_washer
from yoeo_robot.synth.articulated import ArticulatedObject, Joint, ObjectBuilder, Part
from yoeo_robot.synth.containers import (
    build_basket,
    build_bin,
    build_bucket,
    build_jar,
    build_pot,
)
from yoeo_robot.synth.furniture import (
    build_cabinet,
    build_chest,
    build_drawer_chest,
    build_storage_box,
)
from yoeo_robot.synth.household import build_laptop, build_toilet

__all__ = [
    "CATEGORIES",
    "CATEGORY_CLASSES",
    "VARIETIES",
    "ArticulatedObject",
    "Joint",
    "Part",
    "categories_with",
    "generate_object",
]

_Builder = Callable[..., ObjectBuilder]

VARIETIES = ("classic", "wide")
"""Object varieties of :func:`generate_object` (see the module docstring)."""

WIDE_SCALE = (0.8, 1.25)
"""Range of the whole-object scale factor of the wide variety."""

_BUILDERS: dict[str, _Builder] = {
    "cabinet": build_cabinet,
    "drawer_chest": build_drawer_chest,
    "chest": build_chest,
    "box": build_storage_box,
    "bin": build_bin,
    "laptop": build_laptop,
    "toilet": build_toilet,
    "bucket": build_bucket,
    "basket": build_basket,
    "jar": build_jar,
    "pot": build_pot,
    "oven": build_oven,
    "microwave": build_microwave,
    "washer": build_washer,
}

CATEGORIES: tuple[str, ...] = tuple(_BUILDERS)
"""Every category :func:`generate_object` can build."""

CATEGORY_CLASSES: dict[str, frozenset[int]] = {
    "cabinet": frozenset({1, 2, 4, 5}),
    "drawer_chest": frozenset({1, 2, 5}),
    "chest": frozenset({1, 2, 7}),
    "box": frozenset({1, 2, 7}),
    "bin": frozenset({1, 2, 7}),
    "laptop": frozenset({3, 7}),
    "toilet": frozenset({3, 7}),
    "bucket": frozenset({9}),
    "basket": frozenset({9}),
    "jar": frozenset({6}),
    "pot": frozenset({1, 2, 6}),
    "oven": frozenset({1, 3, 4, 5, 8}),
    "microwave": frozenset({1, 3, 4, 8}),
    "washer": frozenset({1, 3, 4, 5, 7, 8}),
}
"""Part class ids each category can contain."""


def categories_with(classes: set[int] | frozenset[int] | list[int]) -> tuple[str, ...]:
    """Categories that can contain at least one of ``classes``, in catalogue order."""
    wanted = set(int(c) for c in classes)
    return tuple(c for c in CATEGORIES if CATEGORY_CLASSES[c] & wanted)


def generate_object(
    category: str | None,
    rng: np.random.Generator,
    *,
    require_class: int | None = None,
    variety: str = "classic",
) -> ArticulatedObject:
    """Build one random object of ``category`` (None: a random category) with joints at rest.

    ``require_class`` makes the object contain at least one part of that class (and, with
    ``category`` None, picks among the categories that can hold it). ``variety`` is one of
    :data:`VARIETIES`. Deterministic for a given generator state. Raises
    :class:`InputError` for an unknown category or variety or a class the category cannot
    contain.
    """
    if variety not in VARIETIES:
        raise InputError(
            f"unknown variety {variety!r} (valid: {', '.join(VARIETIES)})", key="variety"
        )
    if require_class is not None and int(require_class) not in CLASS_NAMES:
        raise InputError(f"unknown part class {require_class!r} (valid 1-9)", key="require_class")
    if category is None:
        pool = CATEGORIES if require_class is None else categories_with({int(require_class)})
        category = pool[int(rng.integers(len(pool)))]
    if category not in _BUILDERS:
        raise InputError(
            f"unknown object category {category!r} (valid: {', '.join(CATEGORIES)})",
            key="category",
        )
    if require_class is not None and int(require_class) not in CATEGORY_CLASSES[category]:
        valid = ", ".join(CLASS_NAMES[c] for c in sorted(CATEGORY_CLASSES[category]))
        raise InputError(
            f"a {category} has no {CLASS_NAMES[int(require_class)]} parts (it can have: {valid})",
            key="require_class",
        )
    require = None if require_class is None else int(require_class)
    if variety == "wide":
        builder = _BUILDERS[category](rng, require, wide=True)
        obj = builder.build(scale=float(rng.uniform(*WIDE_SCALE)))
    else:
        obj = _BUILDERS[category](rng, require).build()
    if require_class is not None and int(require_class) not in obj.classes:
        raise RuntimeFailure(
            f"the {category} generator did not produce a {CLASS_NAMES[int(require_class)]} part"
        )
    unexpected = obj.classes - CATEGORY_CLASSES[category]
    if unexpected:
        raise RuntimeFailure(f"the {category} generator produced undeclared classes {unexpected}")
    return obj
