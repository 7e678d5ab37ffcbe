"""The command line, a face like the HTTP service: it imports the core, never the reverse."""
