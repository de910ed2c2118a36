"""Safety: the follow state machine and the command envelope (``supervisor``), the actions
it asks the flight link for, the rule of who owns the flight mode, and the dead-man."""
