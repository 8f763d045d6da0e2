"""Everything that touches cflib: conventions at the boundary (this issue), and connection,
log blocks, setpoints and e-stop (the flight issue)."""
