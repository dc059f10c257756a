from fcu.cli import main

raise SystemExit(main())
