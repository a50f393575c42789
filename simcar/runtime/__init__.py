"""How simcar runs its work: the process pools every command fans out over, the backends (local pool or Ray) that many runs go to, and the machine facts a
result's last bits depend on. Imports the top-level shared modules only."""
