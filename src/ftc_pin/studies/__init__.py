"""Studies built on the library: the paper's reproduction, the Panda example, campaigns."""
