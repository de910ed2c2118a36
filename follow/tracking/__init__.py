"""Tracker backends for the app and the replay: SiamAPN, NanoTrack v2 and the sim's
oracle, built from the ``tracker`` config section."""
