"""Reading a walk: gait statistics, figures, datasets (DESIGN §6, §8).

The controller and the bodies produce records (which leg swings when, where the feet are);
this package turns them into the seed's measures — step period, duty factor, the delay 3-1,
the gait class of Sect. 4.1 — and into figures and stored datasets.

Modules:

- ``gait`` — gait statistics of one record, host-side numpy (DESIGN §6.1, seed Sect. 4.1);
- ``gait_device`` — the same summary inside a compiled program, jit/vmap-able (DESIGN §6.1);
- ``gait_events`` — swing events of one record for ``gait_device`` (bisection medians);
- ``bitset`` — bit-packed 0/1 time series for the compiled event analysis;
- ``plots`` — footfall diagram (seed Fig. 2), delay 3-1 vs period (seed Fig. 6), continuum maps;
- ``dataset_plots`` — figures of a stored sweep along any swept axis (``walknet plot``);
- ``io`` — Records → xarray Datasets with units and provenance, written to zarr (DESIGN §8);
- ``hexapod_view`` — posture trajectories and stick figures of a walking hexapod (notebook 04);
- ``notebook_widgets`` — the callbacks behind the notebooks' widgets.
"""
