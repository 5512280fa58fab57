"""Link layers (MACs), one file per model, chosen by name through :mod:`.registry`."""
