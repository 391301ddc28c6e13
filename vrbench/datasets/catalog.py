"""The built-in datasets: procedural generators and the real volumes of the study.

The file metadata (dims, dtype, byte order, spacing, SHA-512 of the decompressed bytes, URL) is
copied from ``shared/datasets/MANIFEST.json`` and the Open SciVis Datasets collection
(https://klacansky.com/open-scivis-datasets/); the data itself is never in the package. Files
are looked up in the data directory as ``<file>.raw`` or ``<file>.raw.gz``.
"""

from __future__ import annotations

from vrbench.datasets import procedural
from vrbench.datasets.registry import DatasetSpec

OPEN_SCIVIS = "http://klacansky.com/open-scivis-datasets"


def _scivis(name: str, dims: tuple[int, int, int], sha512: str, description: str,
            **kw) -> DatasetSpec:
    """A uint8 Open SciVis volume, ``<name>_<nx>x<ny>x<nz>_uint8.raw``."""
    stem = f"{name}_{dims[0]}x{dims[1]}x{dims[2]}_uint8"
    return DatasetSpec(name=name, kind="file", description=description, dims=dims,
                       dtype="uint8", file=stem, sha512=sha512,
                       url=f"{OPEN_SCIVIS}/{name}/{stem}.raw", **kw)


def builtin_specs() -> list[DatasetSpec]:
    """Every built-in :class:`~vrbench.datasets.registry.DatasetSpec`, in no particular order."""
    p = procedural
    return [
        # -- procedural ---------------------------------------------------------------------
        DatasetSpec(
            name="marschner_lobb", kind="procedural", in_paper=True, paper_name="Marschner-Lobb",
            description="Marschner-Lobb (1994) test signal, float values in [0, 1] with the "
            "continuous field known; iso-surface at 0.5. Most energy just below Nyquist at 41^3.",
            params=p.MarschnerLobbParams, loader=p.marschner_lobb),
        DatasetSpec(
            name="sphere_shell", kind="procedural",
            description="Smooth Gaussian spherical shell, values in [0, 1], continuous field "
            "known; every view looks alike.", params=p.SphereShellParams, loader=p.sphere_shell),
        DatasetSpec(
            name="checkerboard", kind="procedural",
            description="Kim-Wittenbrink-Pang 3-D checkerboard of 0/1 cells `period` voxels "
            "wide: separates classification order and interpolation kernels.",
            params=p.CheckerboardParams, loader=p.checkerboard),
        DatasetSpec(
            name="ramp", kind="procedural",
            description="Kim-Wittenbrink-Pang linear ramp 0..1 along x (or y, z): exact under "
            "trilinear interpolation, isolates classification and compositing.",
            params=p.RampParams, loader=p.ramp),
        DatasetSpec(
            name="blobs", kind="procedural",
            description="Seeded Gaussian blobs in a hull with a target fill fraction "
            "(compactness) and voxels-per-ray density (pixel content).",
            params=p.BlobsParams, loader=p.blobs),
        # -- the paper's datasets (Meissner et al. 2000, Table 2) ---------------------------
        _scivis("fuel", (64, 64, 64),
                "77fdd7c657da1946bafc84e88c6b8a03ae104a79a5bdec3c7db9257480ef4bf7"
                "2551a08d22fd237c8e387dd2571b575f1a1a11f5f32b1fa4d4ef385d9fe1d613",
                "Simulation of fuel injection into a combustion chamber; the higher the value, "
                "the less air.", in_paper=True, paper_name="Fuel injection"),
        _scivis("neghip", (64, 64, 64),
                "d00f95d1f4cb1da2f3260a722059527ace73514cd57e1c31b6724d18468fd810"
                "02f5da704a0c3c7ccf06a329a975dede38cfacf13387dea9ffd8d7542cae62d0",
                "Spatial probability distribution of the electrons in a high potential protein "
                "molecule.", in_paper=True, paper_name="Neghip"),
        _scivis("skull", (256, 256, 256),
                "6b31b8c3c056e4fca2c908c8feffe1ad4872e1201feafe136ed22178d2593f54"
                "9c4a8328b2f6ec7d7855271f28f7a4981ffae8ced9ff21df11652abe7c0766bc",
                "Rotational C-arm x-ray scan of a phantom of a human skull (volvis.org, Siemens "
                "Medical Solutions). Not in shared/datasets; cthead stands in.",
                in_paper=True, paper_name="Skull"),
        _scivis("aneurism", (256, 256, 256),
                "31f1232cbf75b0182f172375e46cc57fe013c0edaae292f2358e2477052ca974"
                "faae92efd803a2d229172b851b5ddaa461129872b89bd6ce45d43bfe595eed43",
                "Rotational C-arm x-ray angiography of the arteries of the right half of a human "
                "head, with an aneurism.", in_paper=True, paper_name="Blood vessel"),
        _scivis("shockwave", (64, 64, 512),
                "b483bdee37e943e284e146ec2097ed6f263f19e5007916e3eff7e1ad5f8ecd99"
                "db4419cd5eedff236c22727bc2f920fb7dab28ff8e8de4c64866c3efb4e33e6d",
                "Unsteady interaction of a planar shockwave with a randomly perturbed contact "
                "discontinuity.", in_paper=True, paper_name="Shockwave"),
        DatasetSpec(
            name="marschner_lobb_uint8", kind="file", in_paper=True, paper_name="Marschner-Lobb",
            description="Marschner-Lobb (f_M=6, alpha=0.25) at 41^3 quantised to uint8 as "
            "floor(255*rho), like the paper's file.", dims=(41, 41, 41), dtype="uint8",
            file="marschner_lobb_41x41x41_uint8",
            sha512="9c0be0472a6d9dbaf5af8178e34a852b2c559bc6fb90beb8412d1af2538b1b15"
            "7d5fed929c9fe76d9d9103cd0bff0f810956c56b62f1bc3c87d824318da85929",
            notes="Regenerated from the formula (float64); NOT byte-identical to the volvis.org "
            "file, which is this signal shifted by one voxel along x with ~1-2% of voxels off "
            "by one."),
        # -- stand-in and further real volumes ----------------------------------------------
        DatasetSpec(
            name="cthead", kind="file", stand_in_for="Skull",
            description="CT of a cadaver head (Stanford volume archive 'CThead'), 113 axial "
            "slices, values 0..3272; its bone iso-surface stands in for the paper's Skull.",
            dims=(256, 256, 113), dtype="uint16", endianness="little", spacing=(1.0, 1.0, 2.0),
            file="cthead_256x256x113_uint16",
            sha512="79aa4a6e8eeecf6fa4f6ed5c54c40597bee15785d957f53c75ea922b11c3d4ba"
            "eb1499b62aa6aa901b5ad064038d0f13af9bd6826cad85c4989d7f5b057e6f78",
            notes="Converted from the archive's big-endian slices to little-endian; spacing "
            "from general knowledge of the archive (2 mm slices, ~1 mm pixels)."),
        _scivis("engine", (256, 256, 128),
                "f17228483b1b5edb90146eac90ba979531629a2880d9e7a0493a98290da8af6a"
                "c2cf80f2c567a3d08695dc7dd854916c861dad8856b2d5721501954e913de13f",
                "CT scan of two cylinders of an engine block."),
        _scivis("tooth", (103, 94, 161),
                "5ee3d77ae951e129d29062a4fd4d8730fd8670bdaf4d01ddf907848072180cbf"
                "ea8ab897880147d2a79dc7f1d1806a34b32853074eca88f6758e01382469f9f6",
                "Micro-CT of a tooth."),
        _scivis("hydrogen_atom", (128, 128, 128),
                "bc80b55ffc983f41b3981433707b59f6c8b3f16cc9cd3ea18087cb9e734b702e"
                "b1ad0410f36f38881b2e2fa85617dc0858bb2d9fbd3188abb39af43ea84e3521",
                "Spatial probability distribution of the electron in a hydrogen atom in a strong "
                "magnetic field."),
        _scivis("nucleon", (41, 41, 41),
                "5703198390210caac5a9aaa51cfffd822bbf1835cb40bb183cfd946dd1d4c0f0"
                "b72030431c5eed1eb9a30eaaaeb48b00cb97ba3a50b01367c90e00b9ecf00210",
                "Two-body distribution probability of a nucleon in the atomic nucleus 16O."),
        _scivis("silicium", (98, 34, 34),
                "8ef2b9a84eb94693596b57f3f21f5ea75c1c25654011e3aed39a27f5e4259ebb"
                "bd2486ff39bb32b551bb44f3fa25123e7128cfd3fc053134f0806e23bb24a819",
                "Simulation of a silicium grid."),
    ]
