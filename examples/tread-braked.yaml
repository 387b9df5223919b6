# A wheelset with cast-iron tread brakes at 120 km/h over soft pads on 54E1 rail: the wheels
# carry the CNOSSOS-EU roughness of cast-iron blocks (peak about +11 dB at 5 cm wavelength;
# Commission Directive (EU) 2015/996, Appendix G), which both models add to the rail's
# (docs/physics.md §6.1). Compare with disc-braked: wheel_roughness: disc-braked.
# Run: rollnoise simulate --scenario examples/tread-braked.yaml --seconds 3 --out tread.npz
case: soft-200
speed_kmh: 120
track:
  rail: 54E1
  sleeper_mass_kg: 140
wheel: {radius_m: 0.46, unsprung_mass_kg: 600, modes: estimated-920}
wheel_roughness: tread-braked-cast-iron
