"""Sweep files -> runs -> local or SLURM jobs, and the `sweep` command."""
