"""Structure-of-arrays state of a simulation (numba-friendly named tuples of arrays)."""
from typing import NamedTuple

import numpy as np


class Particles(NamedTuple):
    x: np.ndarray        # (N,3) positions, mm
    v: np.ndarray        # (N,3) velocities, mm/ms
    q: np.ndarray        # (N,4) orientations (w,x,y,z), body -> world
    w: np.ndarray        # (N,3) angular velocities, world frame, rad/ms
    r: np.ndarray        # (N,) radii, mm
    m: np.ndarray        # (N,) masses, g
    inertia: np.ndarray  # (N,) moments of inertia 2/5 m r^2, g mm^2
    x0: np.ndarray       # (N,3) positions at t=0 (rod springs act on displacement since t=0)
    tag: np.ndarray      # (N,) int32 particle tags
    F: np.ndarray        # (N,3) total force of the last step
    M: np.ndarray        # (N,3) total moment of the last step


class Bonds(NamedTuple):
    i: np.ndarray          # (M,) first particle
    j: np.ndarray          # (M,) second particle
    D: np.ndarray          # (M,3) bond vector at creation (body frame 1)
    mat: np.ndarray        # (M,) material of each bond: its row of mat_prm
    mat_prm: np.ndarray    # (K, N_MAT) bond materials (bonds.material_rows); the bond
    #                        constants follow from D, the radii and these (beam_constants)
    alive: np.ndarray      # (M,) uint8: BOND_BROKEN, BOND_INTACT, or BOND_FAILING (intact,
    #                        its criterion exceeded 1 this step: removed at the next start)
    crit: np.ndarray       # (M,) failure criterion n + s   } at the last step of the
    energy: np.ndarray     # (M,) stored energy (ESyS's)    } last run (written then
    bend: np.ndarray       # (M,) mb^2/2kb (+ energy: the   } only; the recorded
    #                        work-consistent energy)      } channels hold their sums)
    break_step: np.ndarray  # (M,) int64 step at which the bond was removed, -1 intact
    load: np.ndarray       # (M,9) the bond's loads (world): force on i (-it on j),
    #                        moment on i, moment on j; written in bond order
    ptr: np.ndarray        # CSR per particle: entries ptr[i]..ptr[i+1]-1 of particle i
    idx: np.ndarray        # bond of each entry
    side: np.ndarray       # 0: the particle is the bond's i, 1: its j


class Contacts(NamedTuple):
    i: np.ndarray       # (K,) candidate pairs i < j sorted by (i, j)
    j: np.ndarray
    bond: np.ndarray    # (K,) bond joining the pair, intact at the last build, or -1
    T: np.ndarray       # (K,3) tangential spring (history)
    load: np.ndarray    # (K,9) loads of a touching pair, as Bonds.load (when live)
    live: np.ndarray    # (K,) uint8: the pair is touching (its load is current)
    energy: np.ndarray  # (K,) elastic energy of touching pairs, 0 otherwise
    ptr: np.ndarray     # CSR per particle (as Bonds)
    idx: np.ndarray
    side: np.ndarray
    x_build: np.ndarray  # (N,3) each particle's position when its pairs were last searched
    x_ref: np.ndarray    # (N,3) positions at the last rebuild (its trigger: docs/model.md §7)


class Walls(NamedTuple):
    rod_k: np.ndarray       # (N,) rod spring/contact stiffness k = kw*pi*r
    rod_bonded: np.ndarray  # (N,) uint8, currently glued to the rod
    rod_tagged: np.ndarray  # (N,) uint8, eligible for the rod glue (esys_rebond)
    ball_k: np.ndarray      # (N,) ball contact stiffness k = ksb*pi*r
    top_bonded: np.ndarray  # (N,) uint8, glued to the top platen (UCS / tension tests)
    wall_d: np.ndarray      # (2,) displacement along y of the rod/bottom platen and the top
    wall_v: np.ndarray      # (2,) their target velocities (reached after P_WALL_RAMP steps)
    rod_T: np.ndarray       # (N,3) tangential spring of a frictional rod/anvil contact


# float parameters (prm)
# (P_ROD_MU_S, P_ROD_MU_D: friction of the rod/anvil plane; P_ROD_KS: its tangential
# stiffness over its normal one; P_BALL_ANVIL_K: the ball's contact with that plane)
# (P_BALL_FACE: how far the impactor reaches below its centre: its radius, 0 for a flat face)
(P_DT, P_GX, P_GY, P_GZ, P_SKIN, P_RMAX, P_CY, P_CNU, P_MU_S, P_MU_D, P_BALL_R, P_BALL_M,
 P_BALL_V0, P_BALL_RAMP, P_ROD_BAND, P_KE_LIMIT, P_WALL_RAMP, P_ROD_MU_S, P_ROD_MU_D,
 P_ROD_KS, P_BALL_ANVIL_K, P_BALL_FACE) = range(22)
N_PRM = 22
# integer parameters (iprm)
# (I_FULL_SEARCH: every list update searches all pairs, no refresh of the moved particles
# only; the same forces, for tests and benchmarks)
# (I_ROD_FRICTION: the rod plane's contact is frictional, an anvil or target plate)
# (I_BALL_FLAT: the impactor is a flat-faced cylinder, its centre the middle of its face)
(I_BALL_MODE, I_ROD_CONTACT, I_ROD_REBOND, I_CONTACTS, I_CONTACT_DELAY, I_FULL_SEARCH,
 I_ROD_FRICTION, I_BALL_FLAT) = range(8)
N_IPRM = 8
BALL_NONE, BALL_KINEMATIC, BALL_DYNAMIC = 0, 1, 2
# ball state (ball)
(B_X, B_Y, B_Z, B_VX, B_VY, B_VZ, B_FX, B_FY, B_FZ, B_WORK, B_Y0) = range(11)
N_BALL = 11

# recorded channels, in order; column names carry units
CHANNELS = (
    "step", "time_ms", "rod_force_N", "ball_force_x_N", "ball_force_N", "ball_force_z_N",
    "ball_y_mm", "ball_velocity_mm_per_ms", "intact_bonds", "kinetic_energy_mJ",
    "rotational_energy_mJ", "bond_energy_mJ", "contact_energy_mJ", "rod_energy_mJ",
    "ball_contact_energy_mJ", "gravity_potential_mJ", "ball_work_mJ", "ball_kinetic_energy_mJ",
    "touching_contacts", "bond_elastic_energy_mJ", "top_force_N", "bottom_disp_mm",
    "top_disp_mm",
)
N_CH = len(CHANNELS)

# bond states (Bonds.alive; nonzero = intact)
BOND_BROKEN, BOND_INTACT, BOND_FAILING = 0, 1, 2

# stepper status codes
ST_DONE, ST_BUFFER_FULL, ST_BLOWUP = 0, 1, 2

# integer run state (istate): a rebuild is due (a particle moved skin/2 from x_ref); how
# many; broken bonds; a refresh of the list is due (a particle moved skin/2 from its own
# x_build); how many refreshes; the step of the last rebuild (a broken bond's pair joins
# the contacts if it broke at or before it, with contact_after_break: rebuild); the
# steps between the last two rebuilds
IS_REBUILD, IS_NREBUILD, IS_BROKEN, IS_REFRESH, IS_NREFRESH, IS_JOIN, IS_GAP = range(7)
N_ISTATE = 7

# A step's reduction block (one per MPI rank; a serial run is one rank): row 0 holds
# dense partial sums, each further row one particle touching a wall or the ball (these
# "sparse" channels are summed exactly in particle order, so a dynamic ball moves the
# same way whatever the decomposition).
(H_KE, H_KROT, H_PE, H_DISP2, H_NBRK, H_BOND_E, H_BEND, H_CONT_E, H_TOUCH,
 H_DREF2) = range(10)
(R_IDX, R_ROD_F, R_ROD_E, R_BFX, R_BFY, R_BFZ, R_BALL_E, R_TOP_F) = range(8)
RED_W = 10
PARTICLE_CHUNK = 256    # particles per parallel chunk (fixed: deterministic sums)
# columns of Bonds.load / Contacts.load: force on i, moment on i, moment on j
L_F, L_M1, L_M2 = 0, 3, 6
N_LOAD = 9
