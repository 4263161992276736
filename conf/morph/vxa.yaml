# A body from a Voxelyze file (.vxa or .vxd): morph=vxa morph.vxa=PATH (its controller's θ:
# python -m vsr_mj.voxelyze import PATH). The file is read as untrusted input (vsr_mj/body/vxa/).
name: vxa
vxa: ???
