"""Operator commands applied to the running app, whichever way they came (MQTT, the page,
the ground station): one handler, one command at a time."""
