"""The asyncio follow-me application: the loops that tie sources, tracker, control,
safety and the links together."""
