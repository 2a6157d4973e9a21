# Soft object presets: spheres for grasping, read by grasp_sim.soft_objects.load_presets.
#
# SI units throughout: m, kg, Pa, N, J. Every number says where it comes from:
#   published: a measurement, with its source;
#   derived:   computed from other numbers here, with the formula;
#   assumed / design: no published value was at hand, or the number is a modelling choice; each
#              such field is also listed under the preset's `assumed:` so code can tell.
#
# The reduced model's contact stiffness k (N/m per contact point) is the secant of Hertz's
# sphere-on-flat law at the reference force F_ref:
#   E* = 1 / ((1 - nu^2) / E + (1 - nu_pad^2) / E_pad)     (E_pad = inf: E* = E / (1 - nu^2))
#   delta(F) = (9 F^2 / (16 E*^2 R))^(1/3)
#   k = F_ref / delta(F_ref) = (16 E*^2 R F_ref / 9)^(1/3)
# The loader recomputes k and refuses a stated value more than 1 % off. F_ref is the force cap
# where one is published: the reduced model then indents exactly as Hertz where damage is judged.
# Contact damping is derived in code: d = 2 * damping_ratio * sqrt(k m).
#
# Damage thresholds: critical_pressure (Hertz peak pressure p_max = 3F / (2 pi a^2),
# a = (3 F R / (4 E*))^(1/3)), force_cap (normal force of one pad), impact_energy (kinetic energy
# on landing; a drop from height h lands with m g h, g = 9.81 m/s^2). .inf means no limit.
#
# grip_band: [low, high] pad forces (N) a closed force-band gripper squeezes within (the soft
# task's gripper channel). design: low = 3 x the least Coulomb hold of the heaviest fruit,
# 3 m_max g / (2 mu) (the pads' own friction is 1; the margin covers the lift's acceleration),
# rounded up; high = the safe force of the stiffest fruit of the randomisation range (the
# largest pad force no damage rule forbids in any episode) / 1.1, the closing ramp's largest
# overshoot, rounded down; for the firm control, the Franka Hand's 70 N continuous. The loader
# refuses a band outside these bounds.
#
# randomisation: per-episode uniform ranges [low, high] for E (Pa) and mass (kg). Their widths
# are a training design choice (domain randomisation), not measured spreads: +-25 % on E and
# +-10 % on the mass around the nominal values.

finger_pad:
  # design: rigid. The pybullet_data Panda's finger links are rigid bodies; Poisson's ratio is
  # then irrelevant (set to 0).
  youngs_modulus: .inf
  poisson_ratio: 0.0

presets:
  firm:
    # The rigid-like control: behaves like the tasks' rigid 40 mm cube, never damaged.
    radius: 0.02                # design: half the 40 mm edge of the tasks' cube (tasks.Push)
    mass: 1.0                   # design: the tasks' cube mass (tasks.ObjectTask.object_mass)
    youngs_modulus: 1.0e+9      # design: stiff enough that 10 N indents 0.013 mm
    poisson_ratio: 0.35         # design
    contact_stiffness: 772926.0 # derived: (16 E*^2 R F_ref / 9)^(1/3)
    reference_force: 10.0       # design
    damping_ratio: 1.0          # design: critically damped contact, no bounce
    lateral_friction: 0.5       # design: PyBullet's default, as the rigid cube has
    critical_pressure: .inf     # design: the control is never damaged
    force_cap: .inf
    impact_energy: .inf
    randomisation:
      youngs_modulus: [1.0e+9, 1.0e+9]  # design: the control is not randomised
      mass: [1.0, 1.0]
    grip_band: [30.0, 70.0]       # design: 3 x 1.0 x 9.81 / (2 x 0.5) = 29.4, and the hand's 70 N
    assumed: [grip_band, radius, mass, youngs_modulus, poisson_ratio, reference_force, damping_ratio,
              lateral_friction, critical_pressure, force_cap, impact_energy]

  tomato:
    # assumed: a round tomato of 60 mm diameter (fits the Panda's 80 mm opening); no published
    # size was at hand.
    radius: 0.03
    # derived: sphere volume at the density of water (assumed), 1000 * 4/3 pi R^3.
    mass: 0.1131
    # published: E = 0.4 MPa, nu = 0.3 (table of material properties in the Iowa State robotics
    # lab's IROS 2019 cutting paper, robolab-iastate.github.io/papers/IROS19.pdf, as quoted in
    # the DiSECt repository's README_Cooking.md).
    youngs_modulus: 4.0e+5
    poisson_ratio: 0.3
    contact_stiffness: 3592.66  # derived: (16 E*^2 R F_ref / 9)^(1/3); 1.25 mm at 4.5 N
    # derived: = force_cap. Check: whole-tomato firmness 1.22-1.45 N/mm between plates (Batu,
    # J. Food Eng. 61 (2004) 471-475) against this model's k / 2 = 1.80 N/mm for both sides.
    reference_force: 4.5
    damping_ratio: 1.0          # design: critically damped contact, no bounce
    # assumed: PyBullet's default, as for the other fruits. The same table gives 0.18, but
    # against a steel knife, not a finger pad; with it no grasp below the 4.5 N cap holds the
    # tomato through a lift in the simulator (measured: it slips at mu 0.4, holds at 0.5).
    lateral_friction: 0.5
    # published: peak contact stress 0.098-0.11 MPa judged below peel damage (Zu et al.,
    # Agriculture 2022, 12:1233); the upper end is taken as the limit.
    critical_pressure: 1.1e+5
    # published: exocarp puncture force about 4.5 N for mid/late ripe fruit (9.2 N green-ripe)
    # (Zheng et al., Agriculture 2023, 13:2201).
    force_cap: 4.5
    # published: impacts of 0.18 J and more cause latent damage (tomato; reported with Zheng et
    # al. 2023). For this mass: a drop of 16 cm.
    impact_energy: 0.18
    randomisation:
      youngs_modulus: [3.0e+5, 5.0e+5]
      mass: [0.1018, 0.1244]
    grip_band: [3.7, 4.0]         # design: 3 x 0.1244 x 9.81 / (2 x 0.5) = 3.66; 4.5 / 1.1
    assumed: [grip_band, radius, mass, damping_ratio, lateral_friction]

  peach:
    # published: arithmetic mean diameter 60.14 mm, mass 137.37 g ('Tabrizi' peaches; Emadi et
    # al., World Applied Sciences Journal 12(1), 2011, 119-122).
    radius: 0.03007
    mass: 0.13737
    # assumed: no published Young's modulus or Poisson's ratio of peach flesh was at hand;
    # 1 MPa (firmer than the tomato) and the tomato's 0.3.
    youngs_modulus: 1.0e+6
    poisson_ratio: 0.3
    contact_stiffness: 14162.1  # derived: (16 E*^2 R F_ref / 9)^(1/3); 3.1 mm at 44 N
    reference_force: 44.0       # derived: = force_cap
    damping_ratio: 1.0          # design: critically damped contact, no bounce
    lateral_friction: 0.5       # assumed: PyBullet's default; no published value at hand
    # derived: the Hertz peak pressure at the published bruising force of 44 N with this E
    # (assumed), p_max(44 N) = 3F / (2 pi a^2) = 224.9 kPa, so both rules agree.
    critical_pressure: 2.249e+5
    # published: compression loads as low as 44 N for 1 min bruised significantly (Vergano et
    # al., peach bruising: susceptibility to impact, vibration and compression abuse).
    force_cap: 44.0
    # derived: drops of 31 cm onto a steel plate are often enough to bruise (Vergano et al.):
    # m g h = 0.13737 * 9.81 * 0.31.
    impact_energy: 0.4178
    randomisation:
      youngs_modulus: [7.5e+5, 1.25e+6]
      mass: [0.12363, 0.15111]
    grip_band: [4.5, 25.0]        # design: 3 x 0.15111 x 9.81 / (2 x 0.5) = 4.45; the
                                  # pressure rule at the stiffest E (1.25 MPa), 28.2 N / 1.1
    assumed: [grip_band, youngs_modulus, poisson_ratio, damping_ratio, lateral_friction,
              critical_pressure]

  strawberry:
    # derived: an 18 cm drop was 0.026 J (Aliasgarian Najafabadi, Ghasemzadeh and Moghaddam,
    # bruising of 'Selva' and 'Gavita' strawberries, J. Agricultural Machinery, Ferdowsi Univ.
    # of Mashhad): m = E / (g h) = 0.026 / (9.81 * 0.18).
    mass: 0.01472
    # derived: sphere of that mass at the density of water (assumed): (3 m / (4 pi 1000))^(1/3).
    radius: 0.0152
    # assumed: no published Young's modulus or Poisson's ratio of strawberry was at hand;
    # 0.2 MPa (softer than the tomato) and the tomato's 0.3.
    youngs_modulus: 2.0e+5
    poisson_ratio: 0.3
    contact_stiffness: 1001.79  # derived: (16 E*^2 R F_ref / 9)^(1/3); 0.77 mm at 0.77 N
    reference_force: 0.77       # derived: = force_cap
    damping_ratio: 1.0          # design: critically damped contact, no bounce
    lateral_friction: 0.5       # assumed: PyBullet's default; no published value at hand
    # assumed: apple's bruise pressure (bruise area tracks pressures above 0.10 MPa), the only
    # published bruise pressure at hand; no strawberry value was.
    critical_pressure: 1.0e+5
    # assumed from blackberry: pickers apply at most 0.77 N (HortScience 57(5)); no strawberry
    # value was at hand.
    force_cap: 0.77
    # published: 0.022 J, the lowest impact energy tested, already bruised 46 mm^3
    # (Aliasgarian Najafabadi et al., as above).
    impact_energy: 0.022
    randomisation:
      youngs_modulus: [1.5e+5, 2.5e+5]
      mass: [0.01325, 0.01619]
    grip_band: [0.48, 0.7]        # design: 3 x 0.01619 x 9.81 / (2 x 0.5) = 0.476; 0.77 / 1.1
    assumed: [grip_band, radius, youngs_modulus, poisson_ratio, damping_ratio, lateral_friction,
              critical_pressure, force_cap]
