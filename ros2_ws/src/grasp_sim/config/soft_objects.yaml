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
# The loader recomputes k and refuses a stated value more than 1 % off. F_ref is where the
# spring indents exactly as Hertz (less below it, more above); each preset says why its value.
# It sets how far the fruit gives, not what damages it: the damage rules judge the spring's
# force through Hertz whatever F_ref is.
# Contact damping is derived in code: d = 2 * damping_ratio * sqrt(k m).
#
# Damage thresholds, judged on each pad's ELASTIC force k x (the contact spring's; the damping
# term d v of a pad arriving at speed is not a squeeze the fruit bears):
#   critical_pressure: the main rule. Hertz peak pressure p_max = 3F / (2 pi a^2),
#     a = (3 F R / (4 E*))^(1/3), of a flat pad on the sphere. A contact stress holds whatever
#     the contact's shape, so a pressure measured under one geometry carries over to a pad.
#   force_cap: the normal force of one pad; only where a damage force measured with a flat pad or
#     plate is published (.inf otherwise). A probe's puncture force is no flat-pad force: a probe
#     concentrates the load that a pad spreads.
#   impact_energy: kinetic energy on landing; a drop from height h lands with m g h,
#     g = 9.81 m/s^2.
# Each threshold names the contact geometry of the measurement it comes from. .inf means no
# limit.
#
# grip_band: [low, high] pad forces (N) a closed force-band gripper squeezes within (the soft
# task's gripper channel). design: low = 3 x the least Coulomb hold of the heaviest fruit,
# 3 m_max g / (2 mu) (the pads' own friction is 1; the margin covers the lift's acceleration),
# rounded up; high = the safe force of the stiffest fruit of the randomisation range (the
# largest elastic pad force no damage rule forbids in any episode) / 1.1, the closing ramp's
# largest overshoot, rounded down, and never above the Franka Hand's 70 N continuous force
# (grasp_interface.robot_limits.HAND_CONTINUOUS_FORCE; the firm control's top). The loader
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
    # The default fruit (tasks.SoftPickAndPlace.DEFAULT_OBJECT), judged as a flat pad loads it.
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
    # design: near the low end of the grip band (3.7 N), where the scripted expert holds.
    # Check (flat plates): whole-tomato firmness 1.22-1.45 N/mm between plates (Batu, J. Food
    # Eng. 61 (2004) 471-475) against this model's k / 2 = 1.80 N/mm for both sides.
    reference_force: 4.5
    damping_ratio: 1.0          # design: critically damped contact, no bounce
    # assumed: PyBullet's default, as for the other fruits. The same table gives 0.18, but
    # against a steel knife, not a finger pad.
    lateral_friction: 0.5
    # published: peak contact stress 0.098-0.11 MPa judged below peel damage (Zu et al.,
    # Agriculture 2022, 12:1233; finite-element contacts of the tomato with a harvester's net bag
    # and conveyor); the upper end is taken as the limit. A contact stress: Hertz turns it into
    # a flat pad's force, 20.5 N (stiffest fruit, E 0.5 MPa) to 57.0 N (softest, 0.3 MPa).
    # Check (flat-ended 11 mm probe): 9.8 N, a mean pressure of 103 kPa, left ripe tomatoes
    # without visible injury after one loading (Ritenour, Lamb, Stoffella and Sargent, Proc.
    # Fla. State Hort. Soc.; repeated loading of one spot discoloured the softest fruit).
    critical_pressure: 1.1e+5
    # design: no cap. No damage force measured with a flat pad or plate was at hand; the
    # exocarp puncture force (about 4.5 N, Zheng et al. 2023) is a probe's: see tomato_harsh.
    force_cap: .inf
    # published: impacts of 0.18 J and more cause latent damage (tomato; reported with Zheng et
    # al. 2023; the impact surface is not given with the number at hand).
    # For this mass: a drop of 16 cm.
    impact_energy: 0.18
    randomisation:
      youngs_modulus: [3.0e+5, 5.0e+5]
      mass: [0.1018, 0.1244]
    grip_band: [3.7, 18.6]        # design: 3 x 0.1244 x 9.81 / (2 x 0.5) = 3.66; the pressure
                                  # rule at the stiffest E (0.5 MPa), 20.5 N / 1.1 = 18.64
    assumed: [grip_band, radius, mass, reference_force, damping_ratio, lateral_friction,
              force_cap]

  tomato_harsh:
    # HARSH VARIANT, probe-based; never the default. The tomato above with the exocarp PUNCTURE
    # force of a probe as a cap on a flat pad's force. A probe concentrates its load on a small
    # tip; a flat Franka pad spreads the same force over the Hertz contact (the pressure rule
    # allows 20.5-57.0 N), and 9.8 N on an 11 mm probe left ripe tomatoes uninjured (Ritenour et
    # al., as above). So this cap is far stricter than a flat finger requires: a stress test for
    # cautious policies, not a model of bruising.
    radius: 0.03                # as tomato (assumed)
    mass: 0.1131                # as tomato (derived)
    youngs_modulus: 4.0e+5      # as tomato (published)
    poisson_ratio: 0.3
    contact_stiffness: 3592.66  # derived, as tomato
    reference_force: 4.5        # design: = force_cap, where this variant judges damage
    damping_ratio: 1.0          # design
    lateral_friction: 0.5       # assumed, as tomato
    critical_pressure: 1.1e+5   # published, as tomato (Zu et al. 2022)
    # published, PROBE geometry: exocarp rupture force in a puncture test, 9.224 +- 0.901 N at
    # the green-ripe stage, 104 % above the mid/late firm-ripe stage's (9.224 / 2.04 = 4.5 N)
    # (Zheng et al., Agriculture 2023, 13:2201). Applied here to a flat pad as if it were one.
    force_cap: 4.5
    impact_energy: 0.18         # published, as tomato
    randomisation:
      youngs_modulus: [3.0e+5, 5.0e+5]
      mass: [0.1018, 0.1244]
    grip_band: [3.7, 4.0]         # design: 3.66 as tomato; the cap, 4.5 / 1.1 = 4.09
    assumed: [grip_band, radius, mass, reference_force, damping_ratio, lateral_friction]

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
    # design: the published bruising load below; the spring indents as Hertz where the
    # pressure rule binds on the nominal fruit.
    reference_force: 44.0
    damping_ratio: 1.0          # design: critically damped contact, no bounce
    lateral_friction: 0.5       # assumed: PyBullet's default; no published value at hand
    # derived: the Hertz peak pressure at a published bruising load: compression loads as low
    # as 44 N held for 1 min bruised peaches significantly (Vergano, Testin and Newall, peach
    # bruising: susceptibility to impact, vibration and compression abuse, Trans. ASAE 34(5),
    # 1991). The loading surface is not given with the numbers at hand; the load is taken as a
    # flat plate's on the nominal fruit (E assumed): p_max(44 N) = 224.9 kPa.
    critical_pressure: 2.249e+5
    # design: no cap. The 44 N above is judged through the pressure rule: its loading geometry
    # is not stated, so it is no flat-pad force.
    force_cap: .inf
    # derived: drops of 31 cm onto a flat steel plate are often enough to bruise (Vergano et
    # al.): m g h = 0.13737 * 9.81 * 0.31.
    impact_energy: 0.4178
    randomisation:
      youngs_modulus: [7.5e+5, 1.25e+6]
      mass: [0.12363, 0.15111]
    grip_band: [4.5, 25.0]        # design: 3 x 0.15111 x 9.81 / (2 x 0.5) = 4.45; the
                                  # pressure rule at the stiffest E (1.25 MPa), 28.2 N / 1.1
                                  # = 25.6, rounded down
    assumed: [grip_band, youngs_modulus, poisson_ratio, reference_force, damping_ratio,
              lateral_friction, critical_pressure, force_cap]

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
    # design: near the low end of the grip band (0.48 N), where the scripted expert holds; the
    # largest finger force of blackberry pickers (0.77 N, HortScience 57(5)), a grip soft berries
    # take.
    reference_force: 0.77
    damping_ratio: 1.0          # design: critically damped contact, no bounce
    lateral_friction: 0.5       # assumed: PyBullet's default; no published value at hand
    # derived: the Hertz peak pressure at a published bruising load: 'Chandler' strawberries
    # compressed with 9.8 N for 2 s bruised (0.27 cm^3 at 1 C, 0.65 cm^3 at 30 C pulp
    # temperature; Ferreira, Sargent, Brecht and Chandler, HortScience 30(4), 1995, 791). The
    # loading surface is not given with the numbers at hand; the load is taken as a flat
    # plate's on the nominal fruit (E assumed): p_max(9.8 N) = 73.5 kPa, below the apple's
    # 0.10 MPa bruise pressure.
    critical_pressure: 7.346e+4
    # design: no cap. No flat-plate damage force of strawberry was at hand (the 9.8 N above is
    # judged through the pressure rule); the blackberry pickers' 0.77 N is how hard fingers
    # hold, not what bruises.
    force_cap: .inf
    # published: 0.022 J, the lowest impact energy tested, already bruised 46 mm^3
    # (Aliasgarian Najafabadi et al., as above; drops and a pendulum, the impact surface not
    # given with the numbers at hand).
    impact_energy: 0.022
    randomisation:
      youngs_modulus: [1.5e+5, 2.5e+5]
      mass: [0.01325, 0.01619]
    grip_band: [0.48, 5.7]        # design: 3 x 0.01619 x 9.81 / (2 x 0.5) = 0.476; the
                                  # pressure rule at the stiffest E (0.25 MPa), 6.27 N / 1.1
                                  # = 5.70
    assumed: [grip_band, radius, youngs_modulus, poisson_ratio, reference_force, damping_ratio,
              lateral_friction, critical_pressure, force_cap]

# mixes: named sets of presets, for one policy across the produce range (the soft task's
# soft_object may name one, or MIX/PRESET for one of its presets held with the mix's band).
# Each episode draws one of the mix's presets uniformly, then that preset's randomisation. The
# hand squeezes within the band its presets share (the largest low end, the smallest high end),
# as a driver that cannot know which fruit it holds must: produce 4.5-5.7 N (peach's low end,
# strawberry's high end). design: the fruits of the presets above, not the firm control (its
# 30 N low end would crush them) or the probe-capped tomato_harsh (a variant, not a fruit).
mixes:
  produce: [tomato, peach, strawberry]
