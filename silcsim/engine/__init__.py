"""silcsim.engine: the ESyS-compatible bonded-particle DEM core (docs/model.md §2-7)."""
from .bonds import bond_constants, bond_failure_criterion, bond_strain_energy, brittle_beam_bond
from .contacts import frictional_contact
from .heap import keep_freed_memory
from .simulation import Ball, Material, Platens, Rod, Simulation, time_step
from .state import CHANNELS

__all__ = ["Ball", "Material", "Platens", "Rod", "Simulation", "time_step", "CHANNELS",
           "bond_constants", "brittle_beam_bond", "bond_failure_criterion", "bond_strain_energy",
           "frictional_contact"]

keep_freed_memory()     # neighbour lists reuse freed pages (engine.heap)
