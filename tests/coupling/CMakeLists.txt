# tests for coupling/
