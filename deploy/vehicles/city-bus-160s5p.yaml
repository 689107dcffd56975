schema: packtherm.vehicle/1
name: city-bus-12m-160s5p
# Validation vehicle: the city bus of city-bus.yaml on a quarter-size pack (160S5P), so a
# drive loads the cells to ~4C. Used by bench/bench_accuracy.py; not a real bus.
sources:
  - "Table 11 of Thermal Modeling and Prediction of the Lithium-ion Battery Based on Driving Behavior, Energies 15 (2022) 9088, doi:10.3390/en15239088: curb mass, C_D, A, f, r, delta, g, 200 kW motor, pack 512 V / 400 Ah"
  - "not in Table 11, typical 12 m e-bus values: motor peak torque and gear ratio (about 32 kN at the wheel, 3 m/s2 launch), drivetrain efficiency, regen limit, auxiliaries"
body:
  mass_kg: 10500            # Table 11 curb mass (empty bus, as the paper simulates)
  drag_coefficient: 0.6     # Table 11
  frontal_area_m2: 6.0      # Table 11
  rolling_resistance: 0.015 # Table 11
  wheel_radius_m: 0.47825   # Table 11 (478.25 mm)
  rotating_mass_factor: 1.0 # Table 11 delta
  gravity_mps2: 9.8         # Table 11
drivetrain:
  motor_power_max_w: 200000     # Table 11
  motor_torque_max_nm: 2500     # peak, central PMSM
  gear_ratio: 6.2               # final drive
  drivetrain_efficiency: 0.88   # eta of eq. 19: motor x inverter x transmission
  regen_power_max_w: 150000     # motor/inverter charge limit while braking
  regen_min_speed_kmh: 5.0      # regen fades out below this speed
  brake_decel_max_mps2: 5.0     # full brake pedal (service brake)
auxiliary:
  aux_power_w: 5000         # 24 V DC/DC, air compressor, steering pump (HVAC off)
  btms_base_power_w: 600    # coolant pump + fans while the pack is cooled
  btms_cop: 2.5             # chiller: electrical power = heat removed / COP
pack:
  series: 160               # 160 x 3.2 V = 512 V
  parallel: 5               # 5 x 20 Ah = 100 Ah: a small pack whose cells see up to ~4C
