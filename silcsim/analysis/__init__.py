"""silcsim.analysis: fracture measures from recorded series and end states.

Pure numpy/scipy functions, internal units (mm, ms, N, g, mJ):

- ``signals``: low-pass filter, fracture force, deformation, stiffness, fracture energy,
  the per-run ``silc_measures`` and the log-normal fit of the energy distribution;
- ``fragments``: fragments of the intact-bond graph, sieve distribution, NFSA;
- ``stress``: voxel-averaged stress tensor (Eq. 4.6), von Mises and principal stresses.
"""
from .fragments import (
    THESIS_SIEVES_MM,
    broken_bond_radii,
    equivalent_diameter,
    fragment_labels,
    fragment_summary,
    fragments,
    largest_fragment_fraction,
    major_fragments,
    new_fracture_surface_area,
    sieve_distribution,
)
from .signals import (
    breaking_rate,
    collapse_index,
    deformation,
    elastic_window,
    first_contact_index,
    fit_lognormal,
    fracture_energy_integral,
    fracture_energy_triangle,
    fracture_force,
    fracture_over,
    load_collapsed,
    lognormal_cdf,
    lowpass,
    sample_interval,
    silc_measures,
    stiffness,
)
from .stress import principal_stresses, von_mises, voxel_grid, voxel_stress
from .stress_strain import peak_stress, poisson_ratio, youngs_modulus

__all__ = [
    "THESIS_SIEVES_MM", "broken_bond_radii", "equivalent_diameter", "fragment_labels",
    "fragment_summary", "fragments", "largest_fragment_fraction", "major_fragments",
    "new_fracture_surface_area", "sieve_distribution",
    "breaking_rate", "collapse_index", "fracture_over", "deformation",
    "first_contact_index", "fit_lognormal", "fracture_energy_integral",
    "fracture_energy_triangle", "fracture_force", "elastic_window", "load_collapsed",
    "lognormal_cdf", "lowpass",
    "sample_interval", "silc_measures", "stiffness",
    "principal_stresses", "von_mises", "voxel_grid", "voxel_stress",
    "peak_stress", "poisson_ratio", "youngs_modulus",
]
