"""Regenerate ``prospect_d.csv`` from the PROSPECT-D table that ships inside ``prosail``.

Run once, by hand: ``.venv/bin/python assets/spectra/make_prospect_d_csv.py``. The twin reads
the CSV (``twin.spectra.prospect``), never the ``prosail`` package; ``prosail`` is a dev/test
dependency only. The numbers are copied as written in the source file (no re-rounding).
"""

from __future__ import annotations

import pkgutil
from pathlib import Path

HEADER = """\
# PROSPECT-D specific absorption coefficients and refractive index, 1 nm, 400-2500 nm.
# Reference: Feret J.-B., Gitelson A.A., Noble S.D., Jacquemoud S. (2017), PROSPECT-D: Towards
# modeling leaf optical properties through a complete lifecycle, Remote Sensing of Environment
# 193:204-215, doi:10.1016/j.rse.2017.03.004.
# Source: the authors' table dataSpec_PDB.m (January 16th 2017), as shipped in the Python package
# prosail 2.0.5 (J. Gomez-Dans, file prosail/prospect_d_spectra.txt), copied value for value by
# assets/spectra/make_prospect_d_csv.py. The brown-pigment coefficient is provided by Frederic
# Baret (EMMAH, INRA Avignon) and used with his authorization (as stated in the source).
# Columns: wavelength_nm [nm]; nr: refractive index of leaf material [-];
# k_cab: chlorophyll a+b [cm2 ug-1]; k_car: carotenoids [cm2 ug-1];
# k_anth: anthocyanins [cm2 ug-1]; k_brown: brown pigments [arbitrary units];
# k_cw: water [cm-1]; k_cm: dry matter [cm2 g-1].
wavelength_nm,nr,k_cab,k_car,k_anth,k_brown,k_cw,k_cm
"""


def main() -> None:
    raw = pkgutil.get_data("prosail", "prospect_d_spectra.txt")
    if raw is None:
        raise SystemExit("prosail's prospect_d_spectra.txt is not readable")
    rows = []
    for line in raw.decode("utf-8").splitlines():
        if not line.strip() or line.lstrip().startswith("#"):
            continue
        cells = line.split()
        if len(cells) != 8:
            raise SystemExit(f"unexpected row in the source table: {line!r}")
        rows.append(",".join(cells))
    if len(rows) != 2101:
        raise SystemExit(f"expected 2101 rows (400-2500 nm), got {len(rows)}")
    out = Path(__file__).with_name("prospect_d.csv")
    out.write_text(HEADER + "\n".join(rows) + "\n", encoding="utf-8")
    print(f"wrote {out} ({len(rows)} rows)")


if __name__ == "__main__":
    main()
