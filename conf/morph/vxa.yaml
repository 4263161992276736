# A body from a Voxelyze file (.vxa or .vxd): morph=vxa morph.vxa=PATH (its controller's θ:
# python -m vsr_mj.voxelyze import PATH). The file is read as untrusted input (vsr_mj/body/vxa/).
name: vxa  # the same for every file: morph.name=NAME gives a file's runs a folder of their own
vxa: ???
