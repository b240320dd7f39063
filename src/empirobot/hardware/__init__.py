"""A person with an arm, and the arm's twin: what the hardware commands do, above the
drivers (empirobot.robot), the vision, the store and the simulator.

- `jog`: the jog screen (TeachState, teach_keys, teach_screen, key_loop) and JogTeacher,
  the person at the keyboard as the learning robot's teacher;
- `teach_session`: `empirobot teach`, taught examples shown by a person, one scene each,
  appended to the one taught-pose CSV (empirobot.taught);
- `doctor`: the doctor's checks of the board, the camera and a data folder, and their
  report;
- `twin`: a fake SSC-32 whose servo outputs drive a simulated cell, a camera on it, and
  `twin_session` (`empirobot twin`);
- `rehearsal`: a scripted person running the unchanged commands on the twin.

The calibration (and `empirobot calibrate`'s session), the key reader and the
stop-on-signal helpers need only the drivers and live in empirobot.robot (calibration,
keys, safety).
"""
