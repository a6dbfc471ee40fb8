"""``python -m lattice_control``: build the paper's 6 x 5 formation and print its model."""

import sys


def main(argv=None):
    from . import formation_ss, lattice_formation

    formation = lattice_formation((6, 5), k0=0.01, b0=0.05)
    print(formation)
    print(f"grounded Laplacian: {formation.laplacian.shape[0]} x "
          f"{formation.laplacian.shape[1]}, {formation.laplacian.nnz} nonzeros")
    sys_ = formation_ss((6, 5), k0=0.01, b0=0.05, name='formation_6x5')
    print(sys_)
    return 0


if __name__ == '__main__':
    sys.exit(main())
