"""The XDSM's geometry and mass block: planform, mass, cog, inertia and lever arms."""
