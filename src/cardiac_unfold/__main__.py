from cardiac_unfold.cli import main

raise SystemExit(main())
