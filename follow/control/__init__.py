"""Control: the PID visual-servoing controller and its one-axis PID."""
