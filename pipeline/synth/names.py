"""Names of the synthetic scenarios (no heavy imports: the CLI reads them for --help)."""

SCENARIOS = {
    "paper": "the published run (launch angle 30 deg, 0.7 MPa): entry state and Table 1",
    "steep": "steep entry (about 70 deg) with a nose-up pitch rate, travel to -x on shore",
    "shallow": "shallow entry (about 40 deg) of a 1.5 m body pitching strongly nose-down",
    "murky": "paper-like entry in dark turbid water with strong noise, overcast sky",
    "bright": "bright wall behind the flight, clear bright water, 1280 x 800 cameras",
}
