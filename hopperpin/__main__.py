from hopperpin.cli import main

raise SystemExit(main())
