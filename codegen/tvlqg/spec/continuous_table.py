"""The ``[plant.continuous]`` table: a continuous plant with dead time, replaced by its exact
discrete model (:func:`tvlqg.spec.continuous.c2d`) before the rest of the spec is validated.

    [plant.continuous]
    A = [[-0.2]]          # dx/dt = A x + B u(t - input_delay) + w
    B = [[0.4]]
    dt = 1.0              # sample period, seconds (zero-order hold)
    input_delay = 2.3     # seconds: one for all inputs, or a list with one per input
    w_intensity = [[0.01]]  # optional: continuous process-noise intensity -> noise.w_cov
    Bbar = [[0.04]]       # optional: input-gain uncertainty held over a sample -> plant.Bbar

The table replaces ``plant.A``, ``plant.B`` and ``plant.Bbar`` (and ``noise.w_cov`` when
``w_intensity`` is given); a discrete ``plant.Abar`` may still be given.
"""

from __future__ import annotations

from typing import Any, Mapping

from tvlqg.common.errors import SpecError
from tvlqg.spec import fields as sf

CONTINUOUS_KEYS = ("A", "B", "dt", "input_delay", "w_intensity", "Bbar")
PATH = "plant.continuous"


def sample_period(doc: Mapping[str, Any]) -> float | None:
    """dt of a spec with ``[plant.continuous]`` (validated by :func:`expand_continuous`)."""
    plant = doc.get("plant")
    if isinstance(plant, Mapping) and isinstance(plant.get("continuous"), Mapping):
        return float(plant["continuous"]["dt"])
    return None


def dimension_sources(doc: Mapping[str, Any]) -> dict[str, str]:
    """Where n, m and the largest delay d come from in a spec with ``[plant.continuous]`` (its
    A, B and input_delay), for messages about the discrete plant; {} for a discrete plant."""
    plant = doc.get("plant")
    if not isinstance(plant, Mapping) or "continuous" not in plant:
        return {}
    return {"n": f"{PATH}.A", "m": f"{PATH}.B", "d": f"{PATH}.input_delay"}


def expand_continuous(doc: Mapping[str, Any]) -> Mapping[str, Any]:
    """The document with ``[plant.continuous]`` replaced by the discrete plant (unchanged if absent)."""
    plant = doc.get("plant")
    if not isinstance(plant, Mapping) or "continuous" not in plant:
        return doc
    cont = sf.table(plant["continuous"], PATH)
    sf.check_keys(cont, PATH, CONTINUOUS_KEYS, required=("A", "B", "dt"))
    for key in ("A", "B", "Bbar"):
        if key in plant:
            raise SpecError(f"plant.{key}", f"not allowed with [{PATH}]: the discrete model is "
                                            "computed from the continuous one")
    noise = doc.get("noise", {})
    if "w_intensity" in cont and isinstance(noise, Mapping) and "w_cov" in noise:
        raise SpecError("noise.w_cov", f"not allowed with {PATH}.w_intensity (it is computed "
                                       "from the intensity by Van Loan's method)")
    from tvlqg.spec.continuous import c2d  # scipy.linalg: 0.3 s only a continuous plant needs

    disc = c2d(cont["A"], cont["B"], cont["dt"], cont.get("input_delay", 0.0),
               w_intensity=cont.get("w_intensity"), Bbar=cont.get("Bbar"), field=PATH)
    new_plant = {k: v for k, v in plant.items() if k != "continuous"}
    new_plant["A"] = disc.A
    new_plant["B"] = {str(i): b for i, b in disc.B.items()}
    if disc.Bbar:
        new_plant["Bbar"] = {str(i): b for i, b in disc.Bbar.items()}
    out = dict(doc)
    out["plant"] = new_plant
    if disc.w_cov is not None:
        out["noise"] = {**(noise if isinstance(noise, Mapping) else {}), "w_cov": disc.w_cov}
    return out
