# coupling: see issues; targets are added as the module grows.
