"""friction-ident: identify friction in precision drives and test compensators in closed loop."""
__version__ = "0.1.0"
