"""What a run writes: its running figures (``metrics``), the summary and its plots
(``summary``, ``report``), the annotated video."""
