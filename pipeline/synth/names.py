"""Names of the synthetic scenarios (no heavy imports: the CLI reads them for --help)."""

SCENARIOS = {
    "paper": "the published run (launch angle 30 deg, 0.7 MPa): entry state and Table 1",
    "steep": "steep entry (about 70 deg) with a nose-up pitch rate, travel to -x on shore",
    "shallow": "shallow entry (about 40 deg) of a 1.5 m body pitching strongly nose-down",
    "murky": "paper-like entry in dark turbid water with strong noise, overcast sky",
    "bright": "bright wall behind the flight, clear bright water, 1280 x 800 cameras",
}

# families of the randomized corpus (`waterentry synth OUT --look random`)
FAMILIES = {
    "normal": "the body crosses the picture, wholly in view in most frames",
    "closeup": "the body fills 60-90 % of the picture width and leaves through a border",
    "border": "the body enters or leaves through one border (top, bottom, left or right)",
    "pitchover": "the slope goes through 90 deg and beyond (back-flip)",
    "surface": "the body comes in through the free surface: its mirror, an air cavity",
}
CODECS = {"mp4v": ".mp4", "mjpg": ".avi", "ffv1": ".avi"}  # FFV1 in .mkv is not byte-reproducible
