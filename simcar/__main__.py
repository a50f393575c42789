from simcar.cli import main

raise SystemExit(main())
