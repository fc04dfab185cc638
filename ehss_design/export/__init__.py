"""Export layer: the designed controller as Python and C code for hardware."""
