"""The layout of toystar's HDF5 snapshots, SWIFT's: swiftsimio, yt and pynbody open them
as they are. What the writer (snapshot_writer) and the reader (snapshot_reader) share:
the datasets' names and units, and the one map of the code's field names to them.

Layout of every ``snapshot_NNNN.hdf5`` and ``final.hdf5`` (what each reader needs:
docs/snapshots.md):

  /Header      Code = "SWIFT"; NumPart_ThisFile, NumPart_Total, NumPart_Total_HighWord (all
               particles are gas, type 0); BoxSize (3,); Time, Redshift = 0, Scale-factor = 1,
               Dimension = 3, NumFilesPerSnapshot = 1 as 1-element arrays; MassTable (zeros),
               Omega0 = OmegaLambda = 0, HubbleParam = 1, the GADGET Flag_* (0: InternalEnergy
               holds u), Flag_DoublePrecision = 1
  /Units, /InternalCodeUnits   the five "Unit ... in cgs (U_x)", all [1.0]: toystar is
               dimensionless, and the readers show its numbers as cm, g, s
  /Cosmology ("Cosmological run" = [0]), /Policy, /HydroScheme (the kernel, its SWIFT
               gamma = H/h, the smoothing-length convention), /SubgridScheme
  /PartType0   Coordinates (in the box: see below), Velocities, Acceleration (N, 3);
               Masses, ParticleIDs; with pressure Density, Pressure, SoundSpeed,
               InternalEnergy, SmoothingLength (toystar's H) and SmoothingLengths (SWIFT's
               h = H/gamma); soft links with SWIFT's names (Densities, Pressures,
               SoundSpeeds, InternalEnergies, Accelerations). Every dataset carries its
               "U_M exponent", ..., "U_T exponent".
  /Parameters  every scene parameter as "section/key" (effects as "effects/name/key";
               "resolved/..." with the defaults filled in), lambda (G for self-gravity),
               gamma, InitialConditions:periodic = "0", the scene TOML text, the code
               version and its source digest
  /Toystar     attributes step, time; Coordinates in toystar's own frame, bit for bit;
               what a resumed run needs (RestartData: arrays as datasets, single numbers
               as its attributes)

Conventions a reader must know:

* Coordinates lie in [0, BoxSize)^3 with toystar's origin (the centre of the linear
  gravity) at BoxSize/2. The box is the run's: fixed at the first snapshot (4 times
  what the particles and two support radii need, rounded up to a power of two), the
  same in every snapshot of the run and of its resumed parts. A particle that later
  leaves it is written where it is (the run is not periodic).
* toystar's H (SmoothingLength) is the kernel's support radius (W = 0 beyond H).
  SmoothingLengths is SWIFT's h = H/gamma (gamma = 1.825742 for the cubic spline), which
  swiftsimio's images and pynbody's smooth read. yt's SWIFT frontend takes its
  smoothing_length field from SmoothingLength, i.e. H, as its cubic spline's support:
  yt's projections use toystar's kernel exactly. pynbody's cubic spline has support
  2 smooth: for toystar's kernel set its smooth to H/2.
"""

from toystar.physics.smoothing_kernels import BY_NAME

UNIT_NAMES = ("Unit mass in cgs (U_M)", "Unit length in cgs (U_L)", "Unit time in cgs (U_t)",
              "Unit current in cgs (U_I)", "Unit temperature in cgs (U_T)")
# the exponents of (M, L, t, I, T) of each PartType0 dataset, which swiftsimio reads
# as the field's units (without them it returns the field as None)
EXPONENTS = {"Coordinates": (0, 1, 0), "Velocities": (0, 1, -1), "Acceleration": (0, 1, -2),
             "Masses": (1, 0, 0), "ParticleIDs": (0, 0, 0), "Density": (1, -3, 0),
             "Pressure": (1, -1, -2), "SoundSpeed": (0, 1, -1), "InternalEnergy": (0, 2, -2),
             "SmoothingLength": (0, 1, 0), "SmoothingLengths": (0, 1, 0), "Omega": (0, 0, 0),
             "ViscosityParameters": (0, 0, 0)}
# SWIFT's names for toystar's datasets (soft links: pynbody maps only these)
SWIFT_NAMES = {"Densities": "Density", "Pressures": "Pressure", "SoundSpeeds": "SoundSpeed",
               "InternalEnergies": "InternalEnergy", "Accelerations": "Acceleration"}
# the dataset of each per-particle quantity the effects compute, by the one name the
# code gives it (state.fields, Effect.snapshot_fields, Effect.provides): the snapshot's
# names are mapped here alone
DATASET_NAMES = {"density": "Density", "pressure": "Pressure", "sound_speed": "SoundSpeed",
                 "internal_energy": "InternalEnergy", "smoothing_length": "SmoothingLength", "omega": "Omega",
                 "viscosity_alpha": "ViscosityParameters"}  # SWIFT's name (SPHENIX)
# SWIFT's kernel gamma = H / h (support radius over SWIFT's smoothing length): each
# kernel's own (physics/smoothing_kernels)
KERNEL_GAMMA = {name: kernel.gamma for name, kernel in BY_NAME.items()}
