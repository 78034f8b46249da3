# rig_sim's default excitation (config/rig.yaml; rig_bringup --excitation and the launch
# file's excitation:= override it): small enough to leave the vehicle's behaviour alone,
# large enough that the first look at /rig/sensors shows every signal moving (with
# "none" every signal is exactly 0.0, which reads as broken). Studies set their own
# (scenario files, default none); `excitation:=none` gives a still rig.
type: sinusoidal
# assumed: 1 mm, a third of sinusoidal_3mm_20m and well inside the flangeway clearance
# (~±7 mm), so no flange contact; at 200 km/h it gives bogie-frame accelerations of
# ~0.3 m/s^2, clearly non-zero yet far below the EN 14363 hunting limit
lateral_amplitude_m: 0.001  # assumed: see above
# assumed: 20 m, as sinusoidal_3mm_20m: 2.8 Hz at 200 km/h, between the carbody's lateral
# modes (~1 Hz) and the bogies' (several Hz), so it excites neither at resonance
wavelength_m: 20.0  # assumed: see above
cross_level_amplitude_rad: 0.0  # assumed: lateral input only, the signal a newcomer looks at
phase_rad: 0.0  # assumed: any phase shows the same motion
start_distance_m: 0.0  # assumed: moving from the first step
taper_length_m: 20.0  # assumed: one wavelength of ramp-in, so no step at start
