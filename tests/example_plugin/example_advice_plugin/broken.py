"""A deliberately broken plugin module: importing it raises (the tests check the report)."""

raise ImportError("example_advice_plugin.broken is broken on purpose")
