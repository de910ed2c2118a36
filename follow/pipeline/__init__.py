"""The pipeline: one control tick as a functional core (``step``), the operator events it
takes (``operator``), and where a lost target is searched for (``search``). The live app
and the replay both run it."""
