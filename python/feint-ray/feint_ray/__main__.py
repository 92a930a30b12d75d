import sys

from feint_ray.driver import main

sys.exit(main())
